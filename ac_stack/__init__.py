"""The stack's three nodes composed in one process (`ac_stack`)."""
