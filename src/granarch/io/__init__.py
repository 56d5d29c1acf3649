"""I/O layer (above analysis): run configs, the archive store and its run and silo
schemas, state files, exports for OVITO and ParaView, positions files and tables.

The names below are this layer's public API (loaded on first use)."""

from .._lazy import lazy_namespace

_NAMES = {
    # configs
    "ConfigError": "config", "RunConfig": "config", "config_diff": "config",
    "load_config": "config",
    # run archives
    "ArchiveError": "store", "append_tap": "archive", "archive_paths": "archive",
    "copy_archive": "archive", "create_archive": "archive", "load_checkpoint": "archive",
    "load_tap": "archive", "move_archive": "archive", "n_taps": "archive",
    "pack_archive": "archive", "read_config": "archive", "read_schedule": "archive",
    "read_size_distribution": "archive", "read_spans": "archive", "read_taps": "archive",
    "truncate_archive": "archive", "verify_archive": "archive",
    # silo archives
    "is_silo_archive": "silo_archive", "load_clog": "silo_archive",
    "load_silo_checkpoint": "silo_archive", "n_clogs": "silo_archive",
    "read_angles": "silo_archive", "read_clogs": "silo_archive",
    "read_exit_times": "silo_archive", "read_silo_config": "silo_archive",
    # either kind
    "archive_info": "manage", "kind_of": "manage",
    # state files, exports, positions, tables
    "read_state": "statefile", "write_state": "statefile",
    "export_clog": "export", "export_tap": "export", "write_lammps_dump": "export",
    "write_vtu": "export", "PositionsFileError": "positions_csv",
    "read_positions_csv": "positions_csv", "write_csv": "tables", "write_json": "tables",
}
__all__ = [
    "append_tap",
    "archive_info",
    "archive_paths",
    "ArchiveError",
    "config_diff",
    "ConfigError",
    "copy_archive",
    "create_archive",
    "export_clog",
    "export_tap",
    "is_silo_archive",
    "kind_of",
    "load_checkpoint",
    "load_clog",
    "load_config",
    "load_silo_checkpoint",
    "load_tap",
    "move_archive",
    "n_clogs",
    "n_taps",
    "pack_archive",
    "PositionsFileError",
    "read_angles",
    "read_clogs",
    "read_config",
    "read_exit_times",
    "read_positions_csv",
    "read_schedule",
    "read_silo_config",
    "read_size_distribution",
    "read_spans",
    "read_state",
    "read_taps",
    "RunConfig",
    "truncate_archive",
    "verify_archive",
    "write_csv",
    "write_json",
    "write_lammps_dump",
    "write_state",
    "write_vtu",
]
__getattr__, __dir__ = lazy_namespace(__name__, _NAMES)
