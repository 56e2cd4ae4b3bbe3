"""`mocosim export`: a scenario's system for other co-simulation masters.

- `osp`: an Open Simulation Platform configuration (OspSystemStructure.xml) next to copies of
  the FMUs, for libcosim / libcosimpy (`CosimExecution.from_osp_config_file`);
- `ssp`: an SSP 1.0 package (`<name>.ssp`: SystemStructure.ssd + resources/*.fmu), with the
  OSP fixed-step annotation for the step size.

Both carry units, parameter values (element by element), element-wise connections and the
step size. Neither format has a connection latency, so a system with latency is refused; other
masters couple with fixed-step Jacobi, which `coupling: jacobi` reproduces in ours.
"""
from __future__ import annotations

import dataclasses
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr
import io
import re
from xml.etree import ElementTree as ET

from .errors import UserError
from .outputs import copy_new, private_temp, write_new
from .cosim.fmi import INTEGERS
from .cosim.plan import element_connections, start_values, unit_description
from .cosim.system import System


PYTHON_FMU_NEEDS = ("Python 3.11 with numpy, pin (pinocchio) and mocosim installed (a pythonfmu FMU runs the "
                    "mocosim Block it names in the host's Python)")


def python_units(system: System) -> list[str]:
    """The units whose FMU is a pythonfmu FMU (it carries resources/slavemodule.txt)."""
    out = []
    for u in system.units:
        try:
            with zipfile.ZipFile(u.fmu) as z:
                if "resources/slavemodule.txt" in z.namelist():
                    out.append(u.name)
        except (OSError, zipfile.BadZipFile):
            pass
    return out


def check_portable(system: System, allow_python: bool) -> None:
    """Refuse to hand Python FMUs to another tool unless asked to, saying what it needs."""
    names = python_units(system)
    if names and not allow_python:
        raise UserError(f"unit(s) {', '.join(names)} are Python FMUs: a tool that runs them needs {PYTHON_FMU_NEEDS}. "
                        "Use units with a native twin (mocosim list marks them; backend: auto), or --allow-python-fmus to "
                        "export them anyway", key="export")


def _elements(system: System):
    """(unit descriptions, initial values per unit [(name, type, value)], element connections),
    from the same plan as the master's: every value typed and sized, every connection checked."""
    descs = {u.name: unit_description(u) for u in system.units}
    values = {u.name: [(n, descs[u.name].variables[n].type, v) for n, v in start_values(u, descs[u.name]).items()]
              for u in system.units}
    for k, c in enumerate(system.connections):
        if c.latency_ns or c.timing is not None:
            raise UserError("OSP and SSP have no connection latency: export a system without latency",
                            key=f"connections[{k}].latency")
    listed = [descs[u.name] for u in system.units]
    conns = [(system.units[si].name, s, system.units[di].name, d)
             for si, s, di, d, *_ in element_connections(system.units, listed, system.connections)]
    return descs, values, conns


def _typed(t, v) -> tuple[str, str]:
    """(the SSP 1.0 / OSP type element of an FMI type, the value written in it): the FMI 3 types
    map to SSP 1.0's (Float32/Float64 -> Real; every integer -> Integer; an enumeration -> Integer
    too: SSP's ssc:Enumeration needs the enumeration defined in the SSD, and its values are
    integers), a Binary is hexadecimal."""
    if t in INTEGERS:
        return "Integer", str(int(float(v)))
    if t == "Boolean":
        return "Boolean", "true" if v not in (False, 0, "false", "0") else "false"
    if t == "String":
        return "String", str(v)
    if t == "Binary":
        return "Binary", bytes(v or b"").hex()
    return "Real", repr(float(v))



def export_osp(system: System, out_dir: Path, allow_python: bool = False) -> Path:
    """The system as an OSP configuration (OspSystemStructure.xml and the FMUs) in out_dir, for
    libcosim."""
    check_portable(system, allow_python)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    _, values, conns = _elements(system)
    h = system.period_ns * 1e-9
    lines = ['<?xml version="1.0" encoding="utf-8"?>',
             '<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">',
             f"  <StartTime>{system.start_ns * 1e-9!r}</StartTime>", f"  <BaseStepSize>{h!r}</BaseStepSize>",
             "  <Algorithm>fixedStep</Algorithm>", "  <Simulators>"]
    for u in system.units:
        src = f"{u.name}.fmu"
        copy_new(u.fmu, out_dir / src)
        step = (u.period_ns or system.period_ns) * 1e-9
        lines.append(f'    <Simulator name={quoteattr(u.name)} source={quoteattr(src)} stepSize="{step!r}">')
        lines.append("      <InitialValues>")
        for name, t, v in values[u.name]:
            tag, val = _typed(t, v)
            lines.append(f"        <InitialValue variable={quoteattr(name)}><{tag} value={quoteattr(val)}/></InitialValue>")
        lines += ["      </InitialValues>", "    </Simulator>"]
    lines += ["  </Simulators>", "  <Connections>"]
    for su, a, du, b in conns:
        lines.append(f"    <VariableConnection><Variable simulator={quoteattr(su)} name={quoteattr(a)}/>"
                     f"<Variable simulator={quoteattr(du)} name={quoteattr(b)}/></VariableConnection>")
    lines += ["  </Connections>", "</OspSystemStructure>"]
    path = out_dir / "OspSystemStructure.xml"
    write_new(path, "\n".join(lines) + "\n")
    return path


def _fmi3_names(u) -> dict[int, tuple[str, bool]]:
    """An FMI 3 unit's variables by value reference: (name, is an array)."""
    import fmpy

    md = fmpy.read_model_description(str(u.fmu))
    return {int(v.valueReference): (v.name, bool(getattr(v, "dimensions", None))) for v in md.modelVariables}


def _ssp_connections(system: System, descs, conns) -> list[tuple[str, str, str, str]]:
    """The element connections as SSP connectors name them: FMI 2 variables element by element
    (`q[1]`, its structured name), FMI 3 arrays whole (`q`, its own name: SSP 1.0 has no array
    element); an array connected otherwise than whole and in order is refused."""
    v3 = {u.name: _fmi3_names(u) for u in system.units if descs[u.name].fmi_version.startswith("3")}

    def end(unit, element):
        var = descs[unit].variables[element]
        if unit not in v3:
            return unit, element, None
        name, array = v3[unit][var.vr]
        return unit, name, (var.index, var.size) if array else None

    out, arrays = [], {}
    for su, a, du, b in conns:
        (su, a, sa), (du, b, da) = end(su, a), end(du, b)
        if sa is None and da is None:
            out.append((su, a, du, b))
            continue
        if sa is None or da is None or sa != da:  # the same place in arrays of one size, else not whole
            raise UserError(f"{su}.{a} -> {du}.{b}: SSP 1.0 connects an FMI 3 array only whole, onto an array of its "
                            "size (an array element has no connector name)", key="export")
        seen = arrays.setdefault((su, a, du, b), set())
        seen.add(sa[0])
        if len(seen) == sa[1]:
            out.append((su, a, du, b))
    partial = [k for k, seen in arrays.items() if (k[0], k[1], k[2], k[3]) not in out]
    if partial:
        su, a, du, b = partial[0]
        raise UserError(f"{su}.{a} -> {du}.{b}: only some elements of the array are connected; SSP 1.0 connects an FMI 3 "
                        "array only whole", key="export")
    return out


def export_ssp(system: System, out_dir: Path, name: str = "system", allow_python: bool = False) -> Path:
    """The system as an SSP archive (SystemStructure.ssd and the FMUs) in out_dir. FMI 2 units
    carry their values as parameter bindings, element by element; an FMI 3 unit is the FMU of
    `export_fmu` (the scenario's values as its start values, arrays included: SSP 1.0 has no
    array value) with its scalar values bound too, its connectors named by its own variables."""
    check_portable(system, allow_python)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    descs, values, conns = _elements(system)
    ssp_conns = _ssp_connections(system, descs, conns)
    h = system.period_ns * 1e-9
    x = ['<?xml version="1.0" encoding="UTF-8"?>',
         '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
         'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
         'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
         'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations" '
         f'version="1.0" name={quoteattr(name)}>',
         f"  <ssd:System name={quoteattr(name)}>", "    <ssd:Elements>"]
    fmus: dict[str, bytes] = {}
    for u in system.units:
        x += _component(u, descs[u.name], values[u.name], fmus)
    x += ["    </ssd:Elements>", "    <ssd:Connections>"]
    for su, a, du, b in ssp_conns:
        x.append(f"      <ssd:Connection startElement={quoteattr(su)} startConnector={quoteattr(a)} "
                 f"endElement={quoteattr(du)} endConnector={quoteattr(b)}/>")
    x += ["    </ssd:Connections>", "  </ssd:System>",
          f'  <ssd:DefaultExperiment startTime="{system.start_ns * 1e-9!r}" '
          f'stopTime="{(system.start_ns + system.duration_ns) * 1e-9!r}">',
          '    <ssd:Annotations><ssc:Annotation type="com.opensimulationplatform">'
          f'<osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="{h!r}"/></osp:Algorithm>'
          "</ssc:Annotation></ssd:Annotations>",
          "  </ssd:DefaultExperiment>", "</ssd:SystemStructureDescription>"]
    from .run import safe_name

    path = out_dir / f"{safe_name(name)}.ssp"  # the scenario's name: no path of its own
    with private_temp(path) as tmp, zipfile.ZipFile(tmp, "w") as z:
        z.writestr("SystemStructure.ssd", "\n".join(x) + "\n")
        for u in system.units:
            if u.name in fmus:
                z.writestr(f"resources/{u.name}.fmu", fmus[u.name])
            else:
                z.write(u.fmu, f"resources/{u.name}.fmu")
    return path


def _component(u, d, values: list, fmus: dict) -> list[str]:
    """A unit's SSD component: its connectors and its values as parameter bindings (an FMI 3
    unit's FMU, with its values as start values, put in `fmus`; its scalars bound)."""
    x = [f'      <ssd:Component name={quoteattr(u.name)} source="resources/{u.name}.fmu" '
         'type="application/x-fmu-sharedlibrary">', "        <ssd:Connectors>"]
    if d.fmi_version.startswith("3"):
        names = _fmi3_names(u)
        declared = [(names[v.vr][0], v) for v in d.variables.values() if v.index == 0]
        fmus[u.name] = _valued_fmu(u, d, {n: v for n, _, v in values})
        bound = [(n, t, v) for n, t, v in values if not names[d.variables[n].vr][1]]  # scalars
    else:
        declared = [(v.name, v) for v in d.variables.values()]
        bound = values
    for cname, v in declared:
        if v.causality in ("input", "output", "parameter"):
            tag = _typed(v.type, b"" if v.type == "Binary" else 0)[0]
            x.append(f"          <ssd:Connector name={quoteattr(cname)} kind={quoteattr(v.causality)}>"
                     f"<ssc:{tag}/></ssd:Connector>")
    x.append("        </ssd:Connectors>")
    x += ["        <ssd:ParameterBindings>", "          <ssd:ParameterBinding>", "            <ssd:ParameterValues>",
          '              <ssv:ParameterSet version="1.0" name="values">', "                <ssv:Parameters>"]
    for pname, t, v in bound:
        tag, val = _typed(t, v)
        x.append(f"                  <ssv:Parameter name={quoteattr(pname)}><ssv:{tag} value={quoteattr(val)}/>"
                 "</ssv:Parameter>")
    return x + ["                </ssv:Parameters>", "              </ssv:ParameterSet>",
                "            </ssd:ParameterValues>", "          </ssd:ParameterBinding>", "        </ssd:ParameterBindings>",
                "      </ssd:Component>"]


def _set_starts(root, desc, values: dict) -> None:
    """`values` as start attributes of a modelDescription's tree: FMI 2 on each element's type
    element, FMI 3 on the variable, an array's elements in one list (where all are given)."""
    for sv in root.iter("ScalarVariable"):
        name = sv.get("name")
        if name in values:
            typed = next(iter(sv))
            typed.set("start", _typed(typed.tag, values[name])[1])
    elements: dict = {}  # FMI 3: an array's value reference -> its element names, in order
    for name, var in desc.variables.items():
        elements.setdefault(var.vr, []).append((var.index, name))
    for var in root.find("ModelVariables") if root.get("fmiVersion", "").startswith("3") else ():
        names = [n for _, n in sorted(elements.get(int(var.get("valueReference", -1)), []))]
        if names and all(n in values for n in names):
            var.set("start", " ".join(_typed(var.tag, values[n])[1] for n in names))


def _valued_fmu(u, desc, values: dict) -> bytes:
    """The unit's FMU with `values` (element name -> value) as the start values of its
    modelDescription (FMI 2 per element, FMI 3 an array's elements in one list) and, for a
    native unit, of its resources/unit.txt."""
    with zipfile.ZipFile(u.fmu) as z:
        xml = z.read("modelDescription.xml").decode("utf-8")
        members = [(i, z.read(i.filename)) for i in z.infolist() if i.filename != "modelDescription.xml"]
    root = ET.fromstring(xml)
    _set_starts(root, desc, values)
    for k, (info, data) in enumerate(members):  # a native unit starts from its unit.txt: the same values there
        if info.filename == "resources/unit.txt":
            from mocosim.fmus.native import with_start_values

            # its numbering is FMI 2's: an FMI 3 array's element i is its first element's reference + i
            starts = {desc.variables[name].vr + desc.variables[name].index: v for name, v in values.items()}
            members[k] = (info, with_start_values(data.decode(), starts).encode())
    head = re.match(r"\s*<\?xml[^>]*\?>\s*", xml)
    text = (head.group(0) if head else '<?xml version="1.0" encoding="UTF-8"?>\n') + ET.tostring(root, encoding="unicode")
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", text)
        for info, data in members:
            z.writestr(info, data)
    return buf.getvalue()


def export_fmu(system: System, unit: str, out_dir: Path, allow_python: bool = False) -> Path:
    """One unit of the system as a standalone FMU, out_dir/<unit>.fmu: the unit's FMU with the
    scenario's values for it written as the start values of its modelDescription, so that any
    tool that instantiates it runs the unit as the scenario configured it (a native unit needs
    nothing beyond the system's C and C++ runtime: docs/interop.md)."""
    from .errors import did_you_mean

    names = [u.name for u in system.units]
    if unit not in names:
        raise UserError(f"no unit {unit!r} in this system{did_you_mean(unit, names)} (units: {', '.join(names)})",
                        key="--unit")
    u = system.units[names.index(unit)]
    check_portable(dataclasses.replace(system, units=(u,), connections=()), allow_python)
    desc = unit_description(u)
    data = _valued_fmu(u, desc, start_values(u, desc))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    from .run import safe_name

    path = out_dir / f"{safe_name(unit)}.fmu"
    write_new(path, data)
    return path
