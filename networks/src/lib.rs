//! Network recipes and their builder: turns a declarative recipe into a ready `.net.xml`, `.rou.xml` and `.sumocfg`.
