"""The logger's config section: ``log:`` (MCAP chunking, compression and rotation)."""
from maglevd.config.param import Param

SECTIONS = {
    "log": {
        "compression": Param("zstd", "str", "", "MCAP chunk compression", choices=("zstd", "lz4", "none")),
        "chunk_samples": Param(2000, "int", "", "samples per MCAP chunk", min=1, max=1000000),
        "rotate_mb": Param(0.0, "float", "MB", "daemon: start a new file past this size; 0 = never", min=0.0),
        "rotate_s": Param(0.0, "float", "s", "daemon: start a new file after this long; 0 = never", min=0.0),
    },
}
