"""Files: β and subject tables, model folders, atomic output folders, mesh export, bundled data."""
