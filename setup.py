"""ament_python package tether_hil: plant, controller, recorder and the tether-hil tools."""
import os
import sys
import sysconfig
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'tether_hil'
# site-packages, relative to the prefix: where the .pth that blocks the stop signals of the
# rig's programs from the interpreter's start goes (tether_rig/early_mask.py)
SITE_PACKAGES = os.path.relpath(sysconfig.get_path('purelib'), sys.prefix)

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=['tether_rig', 'tether_sim', 'tether_controller', 'tether_hil',
                                    'tether_rig.*', 'tether_sim.*', 'tether_controller.*',
                                    'tether_hil.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/config/cases', glob('config/cases/*.yaml')),
        ('share/' + PACKAGE + '/config/campaigns', glob('config/campaigns/*.yaml')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.py')),
        (SITE_PACKAGES, ['a0_tether_hil_signals.pth']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='tether_hil developers',
    maintainer_email='tether_hil@example.com',
    description='HIL simulator for tethered satellites with a centre-manifold tension law',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            # tether_rig.entry: each program catches the stop signals before its imports
            'plant = tether_rig.entry:plant',
            'controller = tether_rig.entry:controller',
            'recorder = tether_rig.entry:recorder',
            'view = tether_rig.entry:view',
            'plant_recorder = tether_rig.entry:plant_recorder',
            'tether-hil = tether_rig.entry:tether_hil',
        ],
    },
)
