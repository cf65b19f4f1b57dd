"""Passes: each turns an Asset into a new Asset and reports what it did."""
