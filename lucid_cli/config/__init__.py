"""Configuration: base.yaml is the schema; profiles, ablations and --set overlay it."""

from lucid_cli.config.loader import (
    base_config,
    read_yaml,
    CONFIG_DIR,
    default_config_dir,
    flatten,
    get_path,
    list_profiles,
    load_config,
    parse_override,
)

__all__ = ["CONFIG_DIR", "base_config", "read_yaml", "default_config_dir", "flatten", "get_path", "list_profiles", "load_config", "parse_override"]
