"""The warm parent of every analysis child: `python -m amd_server.music_zygote FD`, started once per server.

It sets one thread for numpy/numba, imports librosa and compiles its numba functions (`music_child.warm_up`),
says "ready", then serves one request per message on the control socket FD (AF_UNIX, SOCK_SEQPACKET): the
message carries the analysis rules (JSON) and, as SCM_RIGHTS, one end of a fresh socket pair; the zygote forks,
the child runs `music_child.child_main` on that socket, and the zygote answers with the child's pid. Forked
from a warm process, a child starts in milliseconds with librosa compiled, and each upload still gets a
process of its own that the server can kill. Children are reaped automatically (SIGCHLD ignored) and die with
the zygote (PR_SET_PDEATHSIG); the zygote exits when the server's end of the control socket closes (the server
stopped or died).
"""

import ctypes
import json
import os
import signal
import socket
import sys

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_name] = "1"  # before numpy and numba load: each child decodes and analyses on one thread

from multiprocessing.connection import Connection  # noqa: E402

from amd_server.music_child import child_main, warm_up  # noqa: E402

PR_SET_PDEATHSIG = 1
MAX_MESSAGE = 16_384  # the rules JSON of one request


def _die_with_parent() -> None:
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


def serve(ctrl: socket.socket) -> None:
    signal.signal(signal.SIGCHLD, signal.SIG_IGN)  # children are reaped by the kernel
    ctrl.send(b"ready")
    while True:
        try:
            message, fds, _, _ = socket.recv_fds(ctrl, MAX_MESSAGE, 1)
        except OSError:
            return
        if not message:  # the server closed the control socket
            return
        if len(fds) != 1:
            for fd in fds:
                os.close(fd)
            ctrl.send(b"0")
            continue
        rules = json.loads(message)
        pid = os.fork()
        if pid == 0:
            try:
                ctrl.close()
                _die_with_parent()
                signal.signal(signal.SIGCHLD, signal.SIG_DFL)
                child_main(Connection(fds[0]), rules)
            finally:
                os._exit(0)
        os.close(fds[0])
        ctrl.send(str(pid).encode())


def main() -> None:
    ctrl = socket.socket(fileno=int(sys.argv[1]))
    warm_up()
    serve(ctrl)


if __name__ == "__main__":
    main()
