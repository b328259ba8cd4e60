"""Frozen episode suites, the resumable runner and result tables.

Built in the leaderboard issue; this package exists now so the layout of
DESIGN.md section 2 is visible from the start.
"""
