# SRVR-PG (Xu, Gao and Gu 2020): VRMPO's recursion with importance weights on the theta_{t-1} term.
name: srvr_pg
