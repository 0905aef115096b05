"""Fault injection: foreign commands, bad inputs; each case fails on a graph without the guard."""
