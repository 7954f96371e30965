"""The secure layout: a per-mission certificate authority and one certificate per process
identity (``pki``), the router's access control list made from the mission (``acl``), and the
Zenoh configuration files of the router and of each client (``zenoh_files``)."""
