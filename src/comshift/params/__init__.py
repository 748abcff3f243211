"""Platform parameters: typed, frozen, loaded from YAML with partial overrides."""

from comshift.params.load import field_table, load_params, with_overrides
from comshift.params.schema import PlatformParams

__all__ = ["PlatformParams", "field_table", "load_params", "with_overrides"]
