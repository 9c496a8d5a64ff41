"""The agents without a network never load torch: ``php eval --agent privileged`` (and autopilot)
starts without torch's seconds of import time."""

import subprocess
import sys

SCRIPT = """
import sys
from php_cli.cli import eval as cli_eval
from php_cli.evaluate.closed_loop import AgentSpec, EvalConfig, _init_worker
for kind in ("privileged", "autopilot"):
    _init_worker(AgentSpec(kind=kind), EvalConfig(), "unused", False)
    AgentSpec(kind=kind).make()
print("torch" in sys.modules)
"""


def test_privileged_and_autopilot_do_not_import_torch():
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False", out.stdout + out.stderr


def test_the_check_sees_torch_once_it_is_imported():
    # The check above can fail: the same script, with torch imported, reports it.
    script = SCRIPT.replace('("privileged", "autopilot")', '("privileged",)').replace(
        'print("torch"', 'import torch\nprint("torch"'
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True"
