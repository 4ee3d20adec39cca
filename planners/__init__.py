"""Planners: the paper's time-optimal trajectory optimization, arc-length path and controller.

Independent of MuJoCo: everything here works on the Pinocchio robot model.
"""
