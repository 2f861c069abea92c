"""The built-in robot catalog: one TOML description file per robot (format of
:mod:`identification.robot_file`)."""
