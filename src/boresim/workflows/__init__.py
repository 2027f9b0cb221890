"""Dataset-level chains: what each command does, as a function that takes typed options and
returns a typed report. The CLI parses arguments, calls one workflow and prints its report.
"""
