"""Who runs a run folder: ``lock.json``, held with a heartbeat by the process running it, so that
a second process (a study's other worker, a second command) waits or refuses instead of writing
into the same folder."""
from __future__ import annotations

import datetime as _datetime
import json
from pathlib import Path

# The holder refreshes its lock this often (s); a lock not refreshed for STALE_AFTER_SECONDS is
# stale (its holder died on another machine); on the holder's own machine a lock whose process
# is gone is stale at once.
HEARTBEAT_SECONDS = 15.0
STALE_AFTER_SECONDS = 120.0
LOCK_FILE = "lock.json"


class RunLock:
    """``lock.json`` in a run folder while a process runs it (a context manager): its host, pid
    and start time, refreshed every :data:`HEARTBEAT_SECONDS` by a thread, removed on exit. A
    second taker waits until the holder is done or the lock is stale (the holder crashed, or its
    machine went away), then takes it over — so a study on many workers never runs one folder
    twice at once, and a run whose worker was killed goes on elsewhere."""

    def __init__(self, run_dir: str | Path, poll_seconds: float = 2.0, say=None):
        self.run_dir = Path(run_dir)
        self.path = self.run_dir / LOCK_FILE
        self.poll_seconds = poll_seconds
        self.say = say or (lambda line: None)
        self.token = None
        self._stop = None

    def __enter__(self) -> "RunLock":
        import os
        import socket
        import threading
        import time
        import uuid

        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.token = uuid.uuid4().hex
        record = json.dumps({"host": socket.gethostname(), "pid": os.getpid(), "token": self.token,
                             "started": _datetime.datetime.now().astimezone().isoformat(timespec="seconds")})
        waiting_said = False
        while True:
            try:
                descriptor = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                holder = self.holder()
                if holder is None or self.is_stale(holder):
                    self._break(holder)
                    continue
                if not waiting_said:
                    self.say(f"{self.run_dir} is being run by {holder.get('host')} pid {holder.get('pid')}; "
                             "waiting for it")
                    waiting_said = True
                time.sleep(self.poll_seconds)
                continue
            with os.fdopen(descriptor, "w") as file:
                file.write(record)
            break
        self._stop = threading.Event()
        threading.Thread(target=self._beat, daemon=True, name=f"lock {self.run_dir.name}").start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        holder = self.holder()
        if holder is not None and holder.get("token") == self.token:
            self.path.unlink(missing_ok=True)

    def _beat(self):
        import os

        while not self._stop.wait(HEARTBEAT_SECONDS):
            try:
                os.utime(self.path)
            except OSError:
                return

    def holder(self) -> dict | None:
        """The lock's record, None when there is none (or it is being written or is unreadable)."""
        try:
            return json.loads(self.path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None

    def is_stale(self, holder: dict) -> bool:
        import socket
        import time

        try:
            age = time.time() - self.path.stat().st_mtime
        except OSError:
            return True
        if age > STALE_AFTER_SECONDS:
            return True
        if holder.get("host") == socket.gethostname():
            try:
                return _process_is_gone(int(holder["pid"]))
            except (KeyError, ValueError, TypeError):
                return False
        return False

    def _break(self, holder: dict | None):
        """Remove a stale (or unreadable) lock; if another taker was quicker, the next
        exclusive create tells."""
        import os
        import time

        if holder is None:  # being written right now, or garbage: garbage only if it stays so
            time.sleep(0.2)
            if self.holder() is not None:
                return
        if holder is not None:
            current = self.holder()
            if current is not None and current.get("token") != holder.get("token"):
                return  # another taker replaced it meanwhile: look again
            self.say(f"{self.run_dir}: taking over the lock of {holder.get('host')} pid {holder.get('pid')} "
                     "(gone)")
        stale = self.path.with_name(f"{LOCK_FILE}.stale-{os.getpid()}-{time.monotonic_ns()}")
        try:
            os.replace(self.path, stale)
            stale.unlink(missing_ok=True)
        except FileNotFoundError:
            pass


def _process_is_gone(pid: int) -> bool:
    """Whether process ``pid`` of this machine has ended: it does not exist, or it is a zombie
    (killed, and not yet reaped by its parent: a test's ``Popen``, a batch system's shell) and so
    runs nothing. Unknown (another user's process) counts as running."""
    import os

    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    try:  # Linux: the state after the command's closing parenthesis in /proc/PID/stat
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state in ("Z", "X")
