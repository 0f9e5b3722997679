"""tether_hil: the rig's tools: bag writer/reader, recorder node, plots and the CLI."""

__version__ = '0.1.0'  # the package version; must equal package.xml and setup.py
