"""Pictures of scenarios and plans.

``figures`` draws with matplotlib (no display needed: figures are rendered off-screen to PNG
bytes). Importing this package imports nothing heavy; import the submodule you need.
"""
