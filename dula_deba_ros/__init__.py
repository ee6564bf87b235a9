"""dula_deba_ros: RULA, REBA and their differentiable surrogates DULA and DEBA for ROS 2.

The package ``__init__`` imports nothing heavy; import the subpackages you need.
"""
__version__ = '0.1.0'
