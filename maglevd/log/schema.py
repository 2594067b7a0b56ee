"""The logger's config section: ``log:`` (MCAP chunking, compression, rotation,
retention and the disk-free floor).  At 20 kHz the daemon's log is about
7.5-10 MB/s (27-36 GB an hour): rotation and retention are on by default."""
from maglevd.config.param import Param

SECTIONS = {
    "log": {
        "compression": Param("zstd", "str", "", "MCAP chunk compression", choices=("zstd", "lz4", "none")),
        "chunk_samples": Param(2000, "int", "", "samples per MCAP chunk", min=1, max=1000000),
        "writer_nice": Param(10, "int", "", "daemon: niceness of the log writer thread while it keeps up (back "
                             "to 0 when blocks queue behind it), so a telemetry subscriber on the same CPU "
                             "preempts it; 0 = leave it", min=0, max=19),
        "rotate_mb": Param(1000.0, "float", "MB", "daemon: start a new file past this size; 0 = never", min=0.0),
        "rotate_s": Param(3600.0, "float", "s", "daemon: start a new file after this long; 0 = never", min=0.0),
        "keep_files": Param(0, "int", "", "daemon: keep at most this many log files of this name (the newest; "
                            "the open one always); 0 = no limit", min=0),
        "max_total_mb": Param(20000.0, "float", "MB", "daemon: delete the oldest complete log files of this "
                              "name while all of them together are larger; 0 = no limit", min=0.0),
        "min_free_mb": Param(1000.0, "float", "MB", "daemon: below this much free space on the log's disk "
                             "logging pauses (a log_paused event) and resumes by itself above 1.2x; 0 = off",
                             min=0.0),
    },
}
