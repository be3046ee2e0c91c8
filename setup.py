"""Build script of coord_ros (an ament_python package; also installable with pip)."""
from glob import glob
import os
import runpy

from setuptools import find_packages, setup

package_name = 'coord_ros'
#: the node executables, from the one table of node kinds (coord_ros/nodes/kinds.py)
KINDS = runpy.run_path(os.path.join(os.path.dirname(os.path.abspath(__file__)), 'coord_ros',
                                    'nodes', 'kinds.py'))

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'bench']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config/scenarios', glob('config/scenarios/*.yaml')),
        ('share/' + package_name + '/config/params', glob('config/params/*.yaml')),
        ('share/' + package_name + '/config/rviz', glob('config/rviz/*.rviz')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    python_requires='>=3.10',
    install_requires=[
        'numpy>=1.24',
        'scipy>=1.10',
        'sympy>=1.12',
        'pyyaml>=6',
        'matplotlib>=3.7',
        'tqdm>=4.60',
        'qpsolvers>=4.3',
        'daqp>=0.5',
        'proxsuite>=0.6',
        'clarabel>=0.6',
        'osqp>=0.6.3',
        'rosbags>=0.10',
    ],
    extras_require={
        'test': ['pytest>=7', 'pytest-xdist>=3.5', 'hypothesis>=6.80', 'flake8>=6',
                 'flake8-quotes>=3.3',
                 'flake8-import-order>=0.18', 'colcon-core', 'colcon-ros',
                 'colcon-python-setup-py', 'dask[distributed]>=2023.1'],
        'dask': ['dask[distributed]>=2023.1'],
        'ros': ['ros-jazzy-rclpy[fastrtps]', 'ros-jazzy-common-interfaces'],
    },
    zip_safe=True,
    maintainer='coord_ros developers',
    maintainer_email='coord_ros@example.com',
    description='Feasible coordination of mobile vehicles under mixed (in)equality constraints.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'coord = coord_ros.__main__:run',
            *(f'{exe} = coord_ros.nodes.start:{exe}' for exe in KINDS['MODULES']),
        ],
    },
)
