"""Sliding variables, control laws and differentiators; numpy only, no ROS."""

from hosm_ros.control.controller import LAWS, ControlStep, Controller, Tracking, controller_schema
from hosm_ros.control.khan import KhanGains, KhanLaw
from hosm_ros.control.sliding import LinearSurface, SurfaceError

__all__ = ['LAWS', 'ControlStep', 'Controller', 'KhanGains', 'KhanLaw', 'LinearSurface',
           'SurfaceError', 'Tracking', 'controller_schema']
