"""scripts/install_service.sh, staged into a DESTDIR (nothing on the host is touched)."""
import os
import subprocess

from tests.conftest import REPO

SCRIPT = os.path.join(REPO, "scripts", "install_service.sh")


def _fake_venv(root, python_target):
    """A venv in DESTDIR/opt/maglevd whose python links to python_target, and
    /usr/local/bin/maglevd linking to its entry script."""
    venv = root / "opt" / "maglevd"
    (venv / "bin").mkdir(parents=True)
    (venv / "bin" / "python").symlink_to(python_target)
    (venv / "pyvenv.cfg").write_text(f"home = {os.path.dirname(python_target)}\n")
    entry = venv / "bin" / "maglevd"
    entry.write_text(f"#!{venv / 'bin' / 'python'}\nimport sys\n")
    entry.chmod(0o755)
    (root / "usr" / "local" / "bin").mkdir(parents=True)
    (root / "usr" / "local" / "bin" / "maglevd").symlink_to(entry)


def _install(root):
    return subprocess.run(["sh", SCRIPT], capture_output=True, text=True, env=dict(os.environ, DESTDIR=str(root)),
                          timeout=60)


def test_a_venv_whose_python_lives_in_a_home_directory_is_refused(tmp_path):
    _fake_venv(tmp_path, "/root/.pyenv/versions/3.11.7/bin/python3.11")
    r = _install(tmp_path)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "ProtectHome" in r.stderr and "/root/.pyenv" in r.stderr and "203/EXEC" in r.stderr
    assert not (tmp_path / "etc" / "systemd" / "system" / "maglevd.service").exists()     # nothing installed


def test_a_system_wide_venv_installs_the_unit_and_a_levitating_config(tmp_path):
    _fake_venv(tmp_path, "/usr/bin/python3")
    r = _install(tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    unit = (tmp_path / "etc" / "systemd" / "system" / "maglevd.service").read_text()
    assert "--log /var/log/maglevd/maglevd.mcap" in unit and "LogsDirectory=maglevd" in unit
    config = (tmp_path / "etc" / "maglevd" / "maglevd.yaml").read_text()
    assert "type: adaptive" in config
