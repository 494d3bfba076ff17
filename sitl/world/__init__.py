"""The world around the vehicle: profiles (TOML), Dryden turbulence, and the per-tick wind and failures."""

from sitl.world.profile import IDEAL, WorldError, WorldProfile, builtin_profiles, load_world
from sitl.world.runtime import World

__all__ = ["IDEAL", "World", "WorldError", "WorldProfile", "builtin_profiles", "load_world"]
