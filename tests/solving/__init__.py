"""Tests of the solving layer."""
