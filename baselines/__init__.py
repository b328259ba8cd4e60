"""Agents as pose proposers (random, oracle, EE-aware, agent-aware, VAT-Mart-style) and their registry.

Built in the controller and pose-module issues; this package exists now so the
layout of DESIGN.md section 2 is visible from the start.
"""
