"""What colcon and pip install: entry points, the ament resource marker, package.xml, config/."""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile

import pytest

# one worker for the whole file under pytest-xdist: its module fixtures are made once
pytestmark = pytest.mark.xdist_group('test_packaging')

EXECUTABLES = {'windrow_centerline_node', 'windrow_centerline_demo', 'windrow_centerline_params',
               'windrow_centerline_benchmark', 'windrow_centerline_replay', 'windrow_centerline_make_slice',
               'windrow_centerline_pack_real', 'windrow_centerline_accuracy', 'windrow_centerline_guidance', 'windrow_centerline_eval',
               'windrow_centerline_soak', 'windrow_centerline_calibrate', 'windrow_centerline_drives'}


@pytest.fixture(scope='module')
def wheel(repo, tmp_path_factory):
    out = tmp_path_factory.mktemp('wheel')
    subprocess.run([sys.executable, '-m', 'pip', 'wheel', '--quiet', '--no-deps', '--no-build-isolation',
                    '-w', str(out), str(repo)], check=True, cwd=out)
    (path,) = out.glob('windrow_centerline-*.whl')
    return zipfile.ZipFile(path)


def package_version(repo) -> str:
    return ET.parse(repo / 'package.xml').getroot().findtext('version')


@pytest.mark.slow  # a wheel built and installed
def test_wheel_installs_share_files(wheel, repo):
    names = set(wheel.namelist())
    version = package_version(repo)
    data = f'windrow_centerline-{version}.data/data/share/'
    assert data + 'ament_index/resource_index/packages/windrow_centerline' in names
    assert data + 'windrow_centerline/package.xml' in names
    for config in (repo / 'config').iterdir():
        assert f'{data}windrow_centerline/config/{config.name}' in names
    for launch in (repo / 'launch').glob('*.launch.*'):
        assert f'{data}windrow_centerline/launch/{launch.name}' in names
    assert 'windrow_centerline/parameters.yaml' in names  # the parameter table the node reads
    assert 'windrow_centerline/evaluation/reference_core.cpp' in names  # what the benchmark builds
    entry_points = wheel.read(f'windrow_centerline-{version}.dist-info/entry_points.txt').decode()
    for executable in EXECUTABLES:
        assert f'{executable} = ' in entry_points
    assert not any(name.startswith('test/') for name in names)


def test_one_version_in_package_xml_setup_py_and_the_changelog(repo):
    import re  # noqa: PLC0415

    version = package_version(repo)
    assert re.fullmatch(r'\d+\.\d+\.\d+', version)
    assert f"version='{version}'" in (repo / 'setup.py').read_text()
    releases = re.findall(r'(?m)^## \[(\d+\.\d+\.\d+)\] - \d{4}-\d{2}-\d{2}$', (repo / 'CHANGELOG.md').read_text())
    assert releases and releases[0] == version, releases  # the newest release is the package's


def test_colcon_finds_the_executables_where_ros2_run_looks(repo):
    # ros2 run looks in lib/<package>; setup.cfg points setuptools' script install there.
    text = (repo / 'setup.cfg').read_text()
    assert 'script_dir=$base/lib/windrow_centerline' in text
    assert 'install_scripts=$base/lib/windrow_centerline' in text
    assert (repo / 'resource' / 'windrow_centerline').is_file()


def test_package_xml_declares_the_runtime_dependencies(repo):
    root = ET.parse(repo / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == 'windrow_centerline'
    assert root.find('export/build_type').text == 'ament_python'
    depends = {e.text for e in root.findall('exec_depend')}
    assert {'rclpy', 'sensor_msgs', 'nav_msgs', 'geometry_msgs', 'visualization_msgs', 'std_msgs',
            'diagnostic_msgs', 'python3-numpy'} <= depends
