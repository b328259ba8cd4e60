"""The shared whole-body controller (MPPI, cost terms, rollout models, task scheduler).

Built in the controller issue; this package exists now so the layout of DESIGN.md
section 2 is visible from the start.
"""
