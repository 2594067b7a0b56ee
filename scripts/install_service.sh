#!/bin/sh
# Install maglevd as a systemd service.  Idempotent: safe to run again after
# every update of the repository.
#
#   sudo scripts/install_service.sh            # install into /
#   DESTDIR=/tmp/stage scripts/install_service.sh   # staged install, no systemctl
#
# - copies scripts/maglevd.service to /etc/systemd/system/ (replacing an older
#   copy; local changes belong in `systemctl edit maglevd`),
# - creates /etc/maglevd/maglevd.yaml from configs/default.yaml if missing
#   (an existing config is never touched),
# - runs `systemctl daemon-reload` when systemd is PID 1, otherwise only prints
#   the commands to run,
# - never enables or starts the service: that is printed for you to do.
set -eu

REPO=$(cd "$(dirname "$0")/.." && pwd)
UNIT_SRC="$REPO/scripts/maglevd.service"
CONFIG_SRC="$REPO/configs/default.yaml"
DESTDIR=${DESTDIR:-}
UNIT_DST="$DESTDIR/etc/systemd/system/maglevd.service"
CONFIG_DIR="$DESTDIR/etc/maglevd"
CONFIG_DST="$CONFIG_DIR/maglevd.yaml"
BIN=/usr/local/bin/maglevd

say() { printf '%s\n' "$*"; }
warn() { printf 'install_service: warning: %s\n' "$*" >&2; }
die() { printf 'install_service: error: %s\n' "$*" >&2; exit 1; }

case "$DESTDIR" in
    ""|/*) ;;
    *) die "DESTDIR must be an absolute path, got '$DESTDIR'" ;;
esac
[ -f "$UNIT_SRC" ] || die "$UNIT_SRC not found"
[ -f "$CONFIG_SRC" ] || die "$CONFIG_SRC not found"
if [ -z "$DESTDIR" ] && [ "$(id -u)" -ne 0 ]; then
    die "run as root (sudo $0), or set DESTDIR for a staged install"
fi

# 1. The unit file.
BIN_PATH="$DESTDIR$BIN"
if [ ! -x "$BIN_PATH" ]; then
    warn "$BIN does not exist yet: install maglevd system-wide (e.g. 'sudo pip install $REPO' with a"
    warn "Python outside /home and /root), or link it: sudo ln -s /path/to/venv/bin/maglevd $BIN"
else
    REAL=$(readlink -f "$BIN_PATH" || printf '%s' "$BIN_PATH")
    INTERP=$(head -n 1 "$REAL" 2>/dev/null | sed -n 's/^#! *\([^ ]*\).*/\1/p')
    # a venv's python is a link to the interpreter it was made from (a pyenv build
    # under /root, say): follow it, and the venv's home, to where the files really are
    INTERP_REAL=$(readlink -f "$INTERP" 2>/dev/null || printf '%s' "$INTERP")
    VENV_HOME=$(sed -n 's/^home *= *//p' "$(dirname "$(dirname "$INTERP")")/pyvenv.cfg" 2>/dev/null || true)
    HIDDEN=""
    for p in "$REAL" "$INTERP" "$INTERP_REAL" "$VENV_HOME"; do
        case "$p" in
            /home/*|/root/*|/run/user/*) HIDDEN="$HIDDEN $p";;
        esac
    done
    if [ -n "$HIDDEN" ]; then
        warn "$BIN runs from$HIDDEN, which ProtectHome=yes hides from the service: it would fail"
        warn "with status 203/EXEC.  Make the venv from a Python outside /home and /root, e.g."
        warn "    /usr/bin/python3 -m venv /opt/maglevd && /opt/maglevd/bin/pip install $REPO"
        warn "    ln -sf /opt/maglevd/bin/maglevd $BIN"
        [ "${FORCE:-0}" = 1 ] || die "not installing a unit that cannot start (FORCE=1 installs it anyway)"
    fi
fi

# 4. Tell systemd, if it is running here.
install -d -m 0755 "$(dirname "$UNIT_DST")"
if [ -f "$UNIT_DST" ] && cmp -s "$UNIT_SRC" "$UNIT_DST"; then
    say "unit:   $UNIT_DST (unchanged)"
    UNIT_CHANGED=no
else
    install -m 0644 "$UNIT_SRC" "$UNIT_DST"
    say "unit:   $UNIT_DST (installed)"
    UNIT_CHANGED=yes
fi

# 2. The configuration: created once, then the operator's.
install -d -m 0755 "$CONFIG_DIR"
if [ -e "$CONFIG_DST" ]; then
    say "config: $CONFIG_DST (kept existing)"
else
    install -m 0644 "$CONFIG_SRC" "$CONFIG_DST"
    say "config: $CONFIG_DST (created from configs/default.yaml)"
fi

# 3. The executable the unit runs.  ProtectHome=yes hides /home, /root and
#    /run/user from the service, so neither maglevd nor its Python may live there
#    (a pyenv or a venv in a home directory will not start).
if [ -z "$DESTDIR" ] && [ "$(cat /proc/1/comm 2>/dev/null || true)" = systemd ] && [ -d /run/systemd/system ]; then
    systemctl daemon-reload
    say "systemd: daemon-reload done"
    [ "$UNIT_CHANGED" = no ] || say "         (a maglevd already running uses the new unit from its next restart)"
    if command -v systemd-analyze >/dev/null 2>&1; then
        systemd-analyze verify "$UNIT_DST" || warn "systemd-analyze verify reported problems (above)"
    fi
else
    if [ -n "$DESTDIR" ]; then
        say "systemd: staged install into $DESTDIR; nothing run.  On the target, first run:"
    else
        say "systemd: not PID 1 here (container?); nothing run.  Once systemd runs, first run:"
    fi
    say "    systemctl daemon-reload"
fi

cat <<EOF

Next steps:
    systemctl enable --now maglevd      # start now and at every boot
    systemctl status maglevd            # state, STATUS= line, last log lines
    journalctl -u maglevd -f            # follow the log
    journalctl -u maglevd -b -p warning # this boot's warnings and errors
    systemctl restart maglevd           # after editing /etc/maglevd/maglevd.yaml
    systemctl stop maglevd              # SIGTERM: safe state, log closed, STOPPING=1
EOF
