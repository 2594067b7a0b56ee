"""What every `maglevd` subcommand shares: exit codes, the error line, the
output-path check, the daemon's control endpoint."""
import os
import signal
import sys

from maglevd.config.loader import ConfigError

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141          # 128 + SIGPIPE: what a shell reports for a writer whose reader left


def fail(message):
    print(f"maglevd: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def check_output_path(path, option="--out"):
    from maglevd.tools.output_path import check_output_path
    try:
        check_output_path(path)
    except ValueError as e:
        raise ConfigError(f"{option} {e}") from None


def refuse_existing(out, source, force, option=""):
    """The exit status of refusing to overwrite `out`, or None to go on: it does not
    exist, --force was given, or it is something the tool refuses itself (a directory,
    the input file).  Like the daemon, which never overwrites a log, no command
    replaces an existing output without --force."""
    if force or not os.path.lexists(out) or os.path.isdir(out):
        return None
    if source and os.path.exists(source) and os.path.exists(out) and os.path.samefile(source, out):
        return None
    return fail(f"{option + ' ' if option else ''}{out}: exists; not overwritten (--force overwrites it)")


def interrupt_on_sigterm():
    def handler(signum, frame):
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, handler)


def add_client_options(p):
    """--runtime-dir and --endpoint: how a client finds the running daemon."""
    p.add_argument("--runtime-dir", help="the daemon's runtime directory (default as the daemon resolves it)")
    p.add_argument("--endpoint", help="control endpoint (default ipc://<runtime-dir>/control.sock)")
    return p


def runtime(args):
    from maglevd.daemon import runtime_dir
    rdir = runtime_dir.resolve(getattr(args, "runtime_dir", None))
    return rdir, args.endpoint or runtime_dir.control_endpoint(rdir)


def ask(args, message, timeout_s=5.0):
    from maglevd.net.control_client import DaemonUnreachable, request
    _, endpoint = runtime(args)
    try:
        return request(endpoint, message, timeout_s)
    except DaemonUnreachable as e:
        print(f"maglevd: {e} (is it running?)", file=sys.stderr)
        return None


def command(args, message):
    """(reply, None) for an accepted request, or (None, exit status): 1 when no
    daemon answers, 2 when it refused (its error printed)."""
    reply = ask(args, message)
    if reply is None:
        return None, 1
    if not reply.get("ok"):
        return None, fail(reply.get("error"))
    return reply, None
