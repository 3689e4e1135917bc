"""Policies for the dbfc-gym environments: the paper's scripted controllers, evaluation, SB3 helpers."""
