"""Live results files: atomic writes, digests, the refusal to resume with other settings, and one
writer per output, whose lock a kill -9 releases."""

import hashlib
import json
import signal
import subprocess
import sys

import pytest

from drake_manip.live_results import check_resumable, exclusive, sha256, write_json


def test_write_json_replaces_the_file_whole_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "results.json"
    write_json(path, {"runs": [1]})
    write_json(path, {"runs": [1, 2]})
    assert json.loads(path.read_text()) == {"runs": [1, 2]}
    assert [p.name for p in tmp_path.iterdir()] == ["results.json"]


def test_sha256_is_the_digest_of_the_bytes(tmp_path):
    path = tmp_path / "w.bin"
    path.write_bytes(b"weights")
    assert sha256(path) == hashlib.sha256(b"weights").hexdigest()


def test_check_resumable_names_every_differing_setting(tmp_path):
    old = {"seed": 0, "task": "clutter", "runs": 10}
    check_resumable(tmp_path / "r.json", old, {"seed": 0, "task": "clutter", "runs": 30}, ("seed", "task"))
    with pytest.raises(SystemExit, match=r"r\.json: cannot resume.*seed 0 \(now 1\); task 'clutter' \(now 'stacking'\)"):
        check_resumable(tmp_path / "r.json", old, {"seed": 1, "task": "stacking"}, ("seed", "task"))


def test_the_output_lock_refuses_a_second_writer_and_is_released_by_kill_9(tmp_path):
    path = tmp_path / "results.json"
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time; from pathlib import Path; "
                               "from drake_manip.live_results import exclusive\n"
                               f"with exclusive(Path({str(path)!r})):\n    print('held', flush=True); time.sleep(60)"],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(SystemExit, match=rf"results.json is being written by process {holder.pid}"):
            with exclusive(path):
                pass
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    with exclusive(path):  # the OS released the dead holder's lock
        pass
