"""The emulated autopilot's inner loops: cascaded position/velocity/attitude/rate control, mixing.

Public entry points: ``Fleet`` (fleet.py), ``ControlParams`` (params.py), the contract in api.py.
"""
