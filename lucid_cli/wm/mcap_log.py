"""The replay buffer as an MCAP log for Foxglove and other MCAP readers (prefill's transitions.mcap).

One channel, `/macro/transitions`, one JSON message per macro transition with every field
named: the continuous state and its successor as {variable: value} objects (the macro
layout's names), the flags as {flag: bool}, the skill and the oracle's label by name, the
guidance offset as {x, y}. The JSON schema lists every property and marks all required.

Time: episodes are laid back to back in (episode, step) order, so `log_time` is one monotonic
timeline on which each episode's steps are contiguous (a plot of one variable follows one
humanoid, never jumps between the parallel envs); `publish_time` and the message's `t` are
episode-local (step x macro period). To look at one episode, filter on its `episode` field.
"""

from __future__ import annotations

import json

import numpy as np

from lucid_cli.wm.buffer import MacroBuffer

TOPIC = "/macro/transitions"
SCHEMA_NAME = "lucid.macro.Transition"


def _names(given: list[str] | None, size: int, prefix: str) -> list[str]:
    names = list(given or [])
    return names if len(names) == size else [f"{prefix}{i}" for i in range(size)]


def transition_schema(cont: list[str], flags: list[str], skills: list[str]) -> dict:
    """The JSON schema of one message: every property typed and required."""
    number, integer = {"type": "number"}, {"type": "integer"}

    def record(names: list[str], kind: dict) -> dict:
        return {"type": "object", "properties": {n: kind for n in names}, "required": list(names),
                "additionalProperties": False}

    skill = {"type": "string", "enum": list(skills)}
    props = {
        "episode": integer, "step": integer, "t": number,
        "skill": skill, "oracle": skill,
        "offset": record(["x", "y"], number), "gate": {"type": "boolean"},
        "s_c": record(cont, number), "s_f": record(flags, {"type": "boolean"}),
        "s_c_next": record(cont, number), "s_f_next": record(flags, {"type": "boolean"}),
        "cont": {"type": "boolean"}, "done": {"type": "boolean"},
    }
    return {"title": SCHEMA_NAME, "type": "object", "properties": props, "required": list(props),
            "additionalProperties": False}


def write_mcap(buf: MacroBuffer, path, macro_dt: float, names: dict[str, list[str]] | None = None,
               skills: list[str] | None = None) -> dict[str, int]:
    """Write every transition of buf to path (see the module docstring); returns {topic: count}.
    `names` gives {"s_c": [...], "s_f": [...]} (defaults c0.., f0..); `skills` the skill names
    by id (defaults skill0..)."""
    from mcap.writer import Writer

    d = buf.data
    cont = _names((names or {}).get("s_c"), buf.d_c, "c")
    flags = _names((names or {}).get("s_f"), buf.d_f, "f")
    n_skills = int(max(d["skill"].max(initial=-1), d["oracle"].max(initial=-1))) + 1
    skills = list(skills or [])
    skills = skills if len(skills) >= n_skills else [f"skill{i}" for i in range(n_skills)]
    schema = transition_schema(cont, flags, skills)
    order = np.lexsort((d["step"], d["episode"]))
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start(profile="", library="lucid")
        sid = w.register_schema(name=SCHEMA_NAME, encoding="jsonschema", data=json.dumps(schema).encode())
        channel = w.register_channel(topic=TOPIC, message_encoding="json", schema_id=sid)
        for seq, i in enumerate(order):
            step = int(d["step"][i])
            msg = {
                "episode": int(d["episode"][i]), "step": step, "t": round(step * macro_dt, 6),
                "skill": skills[int(d["skill"][i])], "oracle": skills[int(d["oracle"][i])],
                "offset": {"x": float(d["offset"][i, 0]), "y": float(d["offset"][i, 1])},
                "gate": bool(d["gate"][i] > 0.5),
                "s_c": dict(zip(cont, d["s_c"][i].tolist())), "s_f": dict(zip(flags, (d["s_f"][i] > 0.5).tolist())),
                "s_c_next": dict(zip(cont, d["s_c_next"][i].tolist())),
                "s_f_next": dict(zip(flags, (d["s_f_next"][i] > 0.5).tolist())),
                "cont": bool(d["cont"][i] > 0.5), "done": bool(d["done"][i] > 0.5),
            }
            w.add_message(channel, log_time=int(round(seq * macro_dt * 1e9)), data=json.dumps(msg).encode(),
                          publish_time=int(round(step * macro_dt * 1e9)), sequence=seq)
        w.finish()
    return {TOPIC: len(order)}


def read_mcap_counts(path) -> dict[str, int]:
    """Message count per topic, read back with the mcap library (decodes every message)."""
    from mcap.reader import make_reader

    counts: dict[str, int] = {}
    with open(path, "rb") as fh:
        for _schema, channel, message in make_reader(fh).iter_messages():
            json.loads(message.data)
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts
