"""Package data: Winter (1991) normal cadence, (Apache-2.0, BioMAC-Sim-Toolbox; see README.md)."""
