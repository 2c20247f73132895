"""ament_python package armdyn_ros (also pip-installable into a venv)."""
from glob import glob
import os

from setuptools import Extension, find_packages, setup

package_name = 'armdyn_ros'


def native_extensions():
    """Every ``armdyn_ros/**/_native_*.c`` is one C extension module (same dotted path).

    Small kernels for the per-call hot paths (C99 + the CPython API); each has
    a pure-numpy fallback, so the package works without them, only slower
    (see docs/setup.md, "The C kernels").
    """
    sources = sorted(glob(os.path.join(package_name, '**', '_native_*.c'), recursive=True))
    return [Extension(os.path.splitext(src)[0].replace(os.sep, '.'), [src],
                      extra_compile_args=['-O2', '-std=c99'])
            for src in sources]


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(include=[package_name, package_name + '.*']),
    ext_modules=native_extensions(),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        (os.path.join('share', package_name, 'config'),
         sorted(f for f in glob('config/*') if os.path.isfile(f))),
        (os.path.join('share', package_name, 'launch'), sorted(glob('launch/*.launch.py'))),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='armdyn maintainers',
    maintainer_email='armdyn@example.com',
    description='Rigid-body dynamics for serial arms as a ROS 2 node (Pinocchio).',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'armdyn_node = armdyn_ros.node:main',
            'armdyn_sim = armdyn_ros.sim:main',
            'armdyn = armdyn_ros.cli:main',
            'armdyn_demo = armdyn_ros.demo:main',
        ],
    },
)
