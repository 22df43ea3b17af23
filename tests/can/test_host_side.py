"""The acquisition host needs the unit file, never the twin: it must run against a real bench."""

import socket
import subprocess
import sys

from refusals import assert_names

HOST_SIDE = ("isu_bench.rig.can.session", "isu_bench.rig.can.client", "isu_bench.rig.can.codec", "isu_bench.rig.can.recorder", "isu_bench.rig.can.transport")

# In a fresh interpreter: refuse to import the twin (a traceback then names the importing line), import the host
# side, then run `isu rig session` against an external rig (a closed port: it fails at the connection, exit 2).
# Loading the unit file validates it with isu_bench.rig.physics, so that one is allowed for the command, never the model.
SCRIPT = r"""
import sys

class NoTwin:
    refused = {"isu_bench.rig.model", "isu_bench.rig.programs.simulation", "isu_bench.rig.physics"}

    def find_spec(self, name, path=None, target=None):
        if name in self.refused or name.rpartition(".")[0] in self.refused:
            raise ImportError(f"the host side imported the twin's {name}")
        return None

no_twin = NoTwin()
sys.meta_path.insert(0, no_twin)
for name in __HOST_SIDE__:
    __import__(name)
loaded = sorted(m for m in sys.modules if m in ("isu_bench.rig.model", "isu_bench.rig.programs.simulation") or m.startswith("isu_bench.rig.physics"))
assert not loaded, loaded

no_twin.refused.discard("isu_bench.rig.physics")
from isu_bench.cli import main
code = main(["rig", "session", "--program", "damping", "--temperature-c", "50", "--current-a", "1", "--frequency-hz", "2",
             "--interface", "socketcand", "--port", str(__PORT__), "--out", __OUT__])
assert code == 2, code
assert "isu_bench.rig.model" not in sys.modules and "isu_bench.rig.programs.simulation" not in sys.modules
print("no twin")
"""

def closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_host_side_imports_no_twin(tmp_path):
    port = closed_port()
    script = (SCRIPT.replace("__HOST_SIDE__", repr(HOST_SIDE)).replace("__PORT__", str(port))
              .replace("__OUT__", repr(str(tmp_path / "runs"))))
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and done.stdout.strip() == "no twin", done.stderr
    assert_names(done.stderr, f"127.0.0.1:{port}", "socketcand")
