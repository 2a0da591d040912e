"""FMPy, an FMI master the rig did not write, steps an FMU (FMI 2.0 or 3.0 Co-Simulation) through the same input sequence
as the rig's test (tests/fmu.rs) and prints its outputs after each step, one CSV row each
(repr: every digit), so that the test compares the two masters' results.

    python fmpy_reference.py FMU DT N INPUT OUTPUTS PARAM=VALUE...

INPUT is the input's name (driven by the test's sequence, input_at), or NAME=FILE: NAME driven
by FILE's values, one per line and period (a rig run's applied inputs).
"""
import math
import sys

from fmpy import read_model_description, extract
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave


def input_at(k, dt):
    # The test's excitation: a 2 Hz sine of 12 V with a 3 V kick every 7th period.
    return 12.0 * math.sin(2.0 * math.pi * 2.0 * k * dt) + (3.0 if k % 7 == 0 else 0.0)


def main():
    fmu, dt, n, inp, outs = sys.argv[1], float(sys.argv[2]), int(sys.argv[3]), sys.argv[4], sys.argv[5].split(",")
    sets = [a.split("=") for a in sys.argv[6:]]
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(fmu)
    out_vr = [vr[o] for o in outs]
    if "=" in inp:
        inp, path = inp.split("=", 1)
        with open(path) as f:
            given = [float(line) for line in f if line.strip()]
        drive = lambda k: given[k]
    else:
        drive = lambda k: input_at(k, dt)
    if md.fmiVersion.startswith("3."):
        s = FMU3Slave(guid=md.guid, unzipDirectory=unzipped,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="reference")
        s.instantiate()
        s.enterInitializationMode(startTime=0.0)
        set_, get = s.setFloat64, s.getFloat64
    else:
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="reference")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        set_, get = s.setReal, s.getReal
    for name, value in sets:
        set_([vr[name]], [float(value)])
    s.exitInitializationMode()
    print(",".join(repr(v) for v in get(out_vr)))
    for k in range(n):
        set_([vr[inp]], [drive(k)])
        s.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
        print(",".join(repr(v) for v in get(out_vr)))
    s.terminate()
    s.freeInstance()


main()
