from glob import glob

from setuptools import find_packages, setup

package_name = 'windrow_centerline'

setup(
    name=package_name,
    version='0.3.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={package_name: ['parameters.yaml', 'evaluation/reference_core.cpp']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py') + glob('launch/*.launch.xml')),
    ],
    # the oldest the tests ran with: numpy 1.21.5, matplotlib 3.5.1 (Ubuntu 22.04's)
    install_requires=['setuptools', 'numpy>=1.21', 'pyyaml', 'rosbags>=0.11', 'pymap3d>=3.0'],
    extras_require={'plots': ['matplotlib>=3.5'], 'cluster': ['dask[distributed]>=2024.1'], 'test': ['pytest']},
    zip_safe=True,
    maintainer='windrow_centerline developers',
    maintainer_email='windrow-centerline@users.noreply.github.com',
    description='Live windrow centerline detection from LiDAR and stereo point clouds.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'windrow_centerline_node = windrow_centerline.cli.run_node:main',
            'windrow_centerline_map = windrow_centerline.cli.windrow_map:main',
            'windrow_centerline_map_check = windrow_centerline.cli.map_check:main',
            'windrow_centerline_demo = windrow_centerline.cli.demo:main',
            'windrow_centerline_params = windrow_centerline.cli.params_files:main',
            'windrow_centerline_benchmark = windrow_centerline.cli.benchmark:main',
            'windrow_centerline_replay = windrow_centerline.cli.replay:main',
            'windrow_centerline_make_slice = windrow_centerline.cli.make_slice:main',
            'windrow_centerline_pack_real = windrow_centerline.cli.pack_real:main',
            'windrow_centerline_accuracy = windrow_centerline.cli.accuracy:main',
            'windrow_centerline_guidance = windrow_centerline.cli.guidance_report:main',
            'windrow_centerline_eval = windrow_centerline.cli.evaluate:main',
            'windrow_centerline_soak = windrow_centerline.cli.soak:main',
            'windrow_centerline_calibrate = windrow_centerline.cli.calibrate:main',
            'windrow_centerline_drives = windrow_centerline.cli.drives:main',
            'windrow_centerline_steering = windrow_centerline.cli.steering_laws:main',
        ],
    },
)
