"""Package data: Dorschky et al. (2019) P01 walking, (Apache-2.0, BioMAC-Sim-Toolbox; see README.md)."""
