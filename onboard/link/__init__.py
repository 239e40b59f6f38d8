"""The MAVLink link: transports, codec and message mapping (the only pymavlink importer)."""
