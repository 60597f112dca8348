"""The documentation against the code: the generated parameter tables, the README's length,
every option the docs use with a tool, the failsafe table, and no citation of material that
is not part of this repository."""
import re
import subprocess
import sys
from pathlib import Path

import pytest

from jethr2_control.supervisor import FAILSAFES
from jethr2_trials import node_docs

ROOT = Path(__file__).resolve().parents[1]
# the command-line tools the docs name (the nodes' own --help is issue 36's)
TOOLS = ('takeoff_trial', 'trial_campaign', 'paper_experiment', 'review_trial',
         'analyze_trial', 'torque_bounds', 'bag_recover')
ALIASES = {'./tasks trial': 'takeoff_trial'}
OPTION = re.compile(r'(?<![\w-])--[a-z][a-z0-9-]*')
INLINE_CODE = re.compile(r'`([^`]+)`')


def user_docs():
    """The pages a user reads for today's commands; the dated notes keep their day's."""
    return [ROOT / 'README.md', *sorted(p for p in (ROOT / 'docs').rglob('*.md')
                                        if 'notes' not in p.relative_to(ROOT / 'docs').parts)]


def code_segments(text):
    """Inline code spans and the lines of indented or fenced code blocks."""
    fenced = False
    for line in text.splitlines():
        if line.lstrip().startswith('```'):
            fenced = not fenced
            continue
        if fenced or line.startswith('    '):
            yield line
        else:
            yield from INLINE_CODE.findall(line)


def options_used(paths):
    """{tool: {option: where}} of every option that follows a tool's name in the docs' code."""
    used = {tool: {} for tool in TOOLS}
    names = {**{tool: tool for tool in TOOLS}, **ALIASES}
    for path in paths:
        for segment in code_segments(path.read_text()):
            for name, tool in names.items():
                for match in re.finditer(rf'(?<![\w/]){re.escape(name)}(?![\w])', segment):
                    rest = segment[match.end():]
                    following = min((rest.find(f' {n}') for n in names if f' {n}' in rest),
                                    default=len(rest))
                    for option in OPTION.findall(rest[:following]):
                        used[tool].setdefault(option, path.name)
    return used


def help_text(tool):
    executable = Path(sys.executable).with_name(tool)
    done = subprocess.run([executable, '--help'], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout


@pytest.fixture(scope='module')
def helps():
    return {tool: help_text(tool) for tool in TOOLS}


def test_every_tool_answers_help_with_its_defaults(helps):
    for tool, text in helps.items():
        assert text.startswith(f'usage: {tool}'), tool
    assert '(default: lockstep)' in helps['takeoff_trial']
    assert '(default: paper)' in helps['trial_campaign']
    assert '(default: P1)' in helps['torque_bounds']
    assert helps['torque_bounds'].count('{dt,tvc,hip_roll}') == 2  # usage and options, dt once


def test_every_option_the_docs_use_exists(helps):
    used = options_used(user_docs())
    assert sum(len(options) for options in used.values()) >= 15  # the docs do use them
    missing = [f'{tool} {option} ({where})' for tool, options in used.items()
               for option, where in options.items() if option not in OPTION.findall(helps[tool])]
    assert missing == []


def test_a_wrong_option_in_the_docs_is_found(tmp_path):
    page = tmp_path / 'page.md'
    page.write_text('Run `takeoff_trial --mission hover --no-such` or\n\n'
                    '    ./tasks trial --seed 3 --plant-param x=1\n')
    used = options_used([page])
    assert set(used['takeoff_trial']) == {'--mission', '--no-such', '--seed', '--plant-param'}


def test_the_node_pages_match_the_parameters_in_the_code():
    assert node_docs.differing_pages() == []


def test_a_changed_parameter_makes_its_page_differ(tmp_path):
    for node in node_docs.NODES:
        text = (node_docs.DOCS / f'{node}.md').read_text()
        (tmp_path / f'{node}.md').write_text(text.replace('`40.0`', '`41.0`', 1))
    assert 'tvc_controller' in node_docs.differing_pages(tmp_path)


def test_the_readme_is_a_guide_of_at_most_150_lines():
    assert len((ROOT / 'README.md').read_text().splitlines()) <= 150


def test_the_failsafe_page_lists_every_trigger_with_its_action():
    page = (ROOT / 'docs' / 'operations' / 'failsafes.md').read_text()
    for trigger, failsafe in FAILSAFES.items():
        row = next(line for line in page.splitlines() if f'`{trigger.value}`' in line)
        assert f'`{failsafe.action.value}`' in row, trigger


def test_nothing_cites_material_outside_the_repository():
    tracked = subprocess.run(['git', 'ls-files', '--cached', '--others', '--exclude-standard'],
                             cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    citing = [name for name in tracked if (ROOT / name).is_file()
              and re.search(r'\bshared/|\.\./shared\b', (ROOT / name).read_text(errors='replace'))
              and name != 'test/test_docs.py']
    assert citing == []
