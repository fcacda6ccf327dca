"""Package definition of eha_control (ament_python)."""

from glob import glob
import importlib.util
from itertools import takewhile
import os
from pathlib import Path
import sys

from setuptools import find_packages, setup

package_name = 'eha_control'
ROOT = Path(__file__).resolve().parent


def compiled_hot_path():
    """
    Return mypyc's extensions of the closed loop's hot path (control/compiled.py).

    EHA_COMPILE=0, or no mypyc at build time: none, and the same sources run
    interpreted.  The digests of what is compiled are recorded for the
    import-time check (scripts/setup.sh removes an earlier in-place build).
    """
    package = ROOT / 'eha_control' / 'control'
    spec = importlib.util.spec_from_file_location('eha_compiled', package / 'compiled.py')
    compiled = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(compiled)
    modules = []
    if os.environ.get('EHA_COMPILE', '1') != '0':
        try:
            from mypyc.build import mypycify
        except ImportError:
            print('eha_control: mypyc not found, the controller and the offline loop run '
                  'interpreted (about 7x and 5x slower; pip install mypy to compile)',
                  file=sys.stderr)
        else:
            os.chdir(ROOT)      # mypyc names modules by their relative paths
            try:
                modules = mypycify(['--config-file', 'setup.cfg', *(
                    str(p.relative_to(ROOT)) for p in compiled.sources(ROOT))],
                    opt_level='3')
            except SystemExit as exc:      # mypy's type errors (another mypy version)
                print(f'eha_control: mypyc failed ({exc}); the hot path runs '
                      'interpreted', file=sys.stderr)
            else:
                write_digests(package, {name: compiled.digest(compiled.source(name, ROOT))
                                        for name in compiled.HOT_PATH})
    return modules


def write_digests(package, digests):
    """Write control/_built.py: what this build compiled, for compiled.check()."""
    source = (package / 'compiled.py').read_text().splitlines(keepends=True)
    header = ''.join(takewhile(lambda line: line.startswith('#'), source))
    lines = ''.join(f"    '{name}':\n        '{value}',\n" for name, value in digests.items())
    (package / '_built.py').write_text(
        f'{header}"""Written by setup.py: the hot-path sources compiled into this build."""'
        f'\n\nDIGESTS = {{\n{lines}}}\n')


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config',
         glob('config/*.yaml') + glob('config/*.xml') + glob('config/*.json')),
        ('share/' + package_name + '/config/rigs', glob('config/rigs/*.yaml')),
        ('share/' + package_name + '/config/scenarios', glob('config/scenarios/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
    ],
    ext_modules=compiled_hot_path(),
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='eha_control maintainers',
    maintainer_email='eha-control@example.com',
    description='Finite-time disturbance-observer control (FTDO + FT-DOTC) of an '
                'electro-hydraulic actuator: rig model, controller, ROS 2 nodes, MCAP '
                'recording and offline analysis.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'eha = eha_control.cli:main',
            'ftdotc_node = eha_control.nodes.ftdotc_node:main',
            'sim_node = eha_control.nodes.sim_node:main',
            'recorder_node = eha_control.nodes.recorder_node:main',
            'replay_node = eha_control.nodes.replay_node:main',
        ],
    },
)
