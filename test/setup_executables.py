"""setup.py's executables, read without running setup() (the tests that run each one)."""
import ast
from pathlib import Path

_SETUP = Path(__file__).resolve().parents[1] / 'setup.py'


def _executables():
    for node in ast.walk(ast.parse(_SETUP.read_text())):
        if isinstance(node, ast.Assign) and any(getattr(t, 'id', None) == 'EXECUTABLES'
                                                for t in node.targets):
            return ast.literal_eval(node.value)
    raise LookupError('setup.py defines no EXECUTABLES')


EXECUTABLES = _executables()
