"""WBDS per-subject anthropometrics (Fukuchi et al. 2018; MIT / CC BY 4.0, see README.md and LICENSE)."""
