"""Bring-up of the rig graph: launch files, graph configurations, the ahis command-line tool and process supervision."""
