"""The mutation score per module after `mutmut run` (./tasks mutate): killed over the mutants
that are not listed as equivalent in test/README.md ("- `mutant name`: reason"). A timeout or
a crash counts as killed: the tests noticed. Exits 1 when a module is below the target."""
import re
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

TARGET = 0.90
DETECTED = {'killed', 'timeout', 'segfault', 'caught by type check'}
EQUIVALENT = re.compile(r'^- `([^`]+)`: ')


def equivalent_mutants(readme):
    return {m.group(1) for line in readme.read_text().splitlines() if (m := EQUIVALENT.match(line))}


def module_of(mutant):
    """jethr2_hw.fans.safety.xǁFanSafetyǁarm__mutmut_3 -> jethr2_hw.fans.safety"""
    return re.split(r'\.x[ǁ_]', mutant, maxsplit=1)[0]


def main():
    output = subprocess.run([Path(sys.executable).with_name('mutmut'), 'results', '--all', 'true'],
                            capture_output=True, text=True, check=True).stdout
    equivalent = equivalent_mutants(Path(__file__).with_name('README.md'))
    counts = defaultdict(lambda: {'killed': 0, 'survived': 0, 'equivalent': 0})
    survivors = []
    for line in output.splitlines():
        name, _, status = line.strip().rpartition(': ')
        if not name:
            continue
        count = counts[module_of(name)]
        if name in equivalent:
            count['equivalent'] += 1
        elif status in DETECTED:
            count['killed'] += 1
        else:
            count['survived'] += 1
            survivors.append(f'{name}: {status}')
    below = []
    print(f'{"module":34} {"killed":>7} {"survived":>9} {"equivalent":>11} {"score":>7}')
    for module, count in sorted(counts.items()):
        judged = count['killed'] + count['survived']
        score = count['killed'] / judged if judged else 1.0
        print(f'{module:34} {count["killed"]:7} {count["survived"]:9} {count["equivalent"]:11} '
              f'{100 * score:6.1f}%')
        if score < TARGET:
            below.append(module)
    if survivors:
        print('\nsurvivors (`.venv/bin/mutmut show NAME` shows one):')
        print('\n'.join(f'  {s}' for s in survivors))
    if below:
        print(f'\nbelow {100 * TARGET:.0f} %: {", ".join(below)}')
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
