#!/bin/sh
# Boot a real systemd as PID 1 of a private PID + mount namespace, host-safe:
# tmpfs on /run, /tmp and /var/tmp (systemd-tmpfiles would empty the host's
# /tmp), overlays on /etc, /usr/local, /var and /opt (installs and units land in
# DIR), every sysinit and timer unit masked but journald, and udev, sysctl,
# binfmt and timesyncd masked too (they act on the host's kernel); the boot
# target is an empty one with DefaultDependencies=no.
#
#     tests/systemd/ns.sh boot DIR      prints systemd's host PID once it is up
#     nsenter -t PID -m -p CMD...       runs CMD inside
#     nsenter -t PID -m -p systemctl poweroff
set -eu
[ "$1" = boot ] || { echo "usage: $0 boot DIR" >&2; exit 2; }
d=$2
mkdir -p "$d"
for x in etc usr_local var opt; do mkdir -p "$d/up_$x" "$d/wk_$x"; done
cat >"$d/boot.sh" <<B
#!/bin/sh
set -e
mount -t tmpfs tmpfs /run
mount -t tmpfs tmpfs /tmp
mount -t overlay overlay -o lowerdir=/etc,upperdir=$d/up_etc,workdir=$d/wk_etc /etc
mount -t overlay overlay -o lowerdir=/usr/local,upperdir=$d/up_usr_local,workdir=$d/wk_usr_local /usr/local
mount -t overlay overlay -o lowerdir=/var,upperdir=$d/up_var,workdir=$d/wk_var /var
mount -t overlay overlay -o lowerdir=/opt,upperdir=$d/up_opt,workdir=$d/wk_opt /opt
mount -t tmpfs tmpfs /var/tmp
cd /etc/systemd/system
for u in \$(ls /lib/systemd/system/sysinit.target.wants /etc/systemd/system/sysinit.target.wants \
             /lib/systemd/system/timers.target.wants /etc/systemd/system/timers.target.wants 2>/dev/null \
             | grep -v ':\$' | grep -v '^\$'); do
  case "\$u" in systemd-journald.service) ;; *) ln -sf /dev/null "\$u" ;; esac
done
for u in systemd-udevd.service systemd-udevd-control.socket systemd-udevd-kernel.socket systemd-udev-trigger.service \
         systemd-udev-settle.service systemd-tmpfiles-clean.timer systemd-tmpfiles-setup.service systemd-sysctl.service \
         systemd-binfmt.service proc-sys-fs-binfmt_misc.automount systemd-timesyncd.service systemd-networkd.service \
         systemd-resolved.service getty.target console-getty.service postgresql.service cron.service; do
  ln -sf /dev/null "\$u"
done
printf '[Unit]\nDescription=an empty target for tests\nDefaultDependencies=no\n' > maglevd-test.target
cd /
export container=other
exec /lib/systemd/systemd --system --unit=maglevd-test.target
B
chmod +x "$d/boot.sh"
setsid unshare --pid --fork --mount --mount-proc --cgroup --propagation private "$d/boot.sh" >"$d/boot.log" 2>&1 </dev/null &
up=$!
i=0
while [ $i -lt 120 ]; do
  pid=$(pgrep -P "$up" -f "systemd --system" 2>/dev/null | head -1 || true)
  if [ -n "$pid" ]; then
    state=$(timeout 5 nsenter -t "$pid" -m -p systemctl is-system-running 2>/dev/null || true)
    case "$state" in running|degraded) echo "$pid"; exit 0;; esac
  fi
  kill -0 "$up" 2>/dev/null || { cat "$d/boot.log" >&2; exit 1; }
  sleep 1
  i=$((i + 1))
done
echo "systemd did not come up in 120 s" >&2
exit 1
