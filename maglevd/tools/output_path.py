"""Refuse an output file that cannot be written, before any work starts."""
import os


def check_output_path(out, source=None):
    """ValueError unless `out` can be written (its directory exists and is writable)
    and is not the input file `source` itself."""
    out = os.fspath(out)
    directory = os.path.dirname(os.path.abspath(out))
    if os.path.isdir(out):
        raise ValueError(f"{out}: is a directory")
    if not os.path.isdir(directory):
        raise ValueError(f"{out}: directory {directory} does not exist")
    if not os.access(directory, os.W_OK):
        raise ValueError(f"{out}: directory {directory} is not writable")
    if source is not None and os.path.exists(out) and os.path.exists(source) and os.path.samefile(out, source):
        raise ValueError(f"{out}: is the input log itself; choose another output path")
