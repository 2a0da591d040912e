"""FMPy, an FMI master the rig did not write, steps an FMU (FMI 2.0 or 3.0 Co-Simulation) through the same input sequence
as the rig's test (tests/fmu.rs) and prints its outputs after each step, one CSV row each
(repr: every digit), so that the test compares the two masters' results.

    python fmpy_reference.py FMU DT N INPUT OUTPUTS PARAM=VALUE...

INPUT is the input's name (driven by the test's sequence, input_at), or NAME=FILE: NAME driven
by FILE's values, one per line and period (a rig run's applied inputs).

A Model Exchange FMU (FMI 3.0, no Co-Simulation) is integrated here as the rig integrates it
(plant-fmu): classical RK4 over --substeps=N equal sub-steps per period (default 1), the input
held, each stage through fmi3SetTime, fmi3SetContinuousStates and
fmi3GetContinuousStateDerivatives, the same arithmetic in the same order.
"""
import math
import sys

from fmpy import read_model_description, extract
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Model, FMU3Slave, fmi3Float64


def input_at(k, dt):
    # The test's excitation: a 2 Hz sine of 12 V with a 3 V kick every 7th period.
    return 12.0 * math.sin(2.0 * math.pi * 2.0 * k * dt) + (3.0 if k % 7 == 0 else 0.0)


def rk4_period(s, t, dt, x, n_sub):
    """One period of the rig's RK4 on the Model Exchange FMU `s` from state `x` at `t`."""
    h = dt / n_sub

    def put(xj):
        s.setContinuousStates((fmi3Float64 * len(xj))(*xj), len(xj))

    def f(tj, xj):
        s.setTime(tj)
        put(xj)
        d = (fmi3Float64 * len(xj))()
        s.getContinuousStateDerivatives(d, len(xj))
        return list(d)

    for j in range(n_sub):
        t0 = t + j * h
        k1 = f(t0, x)
        k2 = f(t0 + 0.5 * h, [a + 0.5 * h * d for a, d in zip(x, k1)])
        k3 = f(t0 + 0.5 * h, [a + 0.5 * h * d for a, d in zip(x, k2)])
        k4 = f(t0 + h, [a + h * d for a, d in zip(x, k3)])
        x = [a + h / 6.0 * (d1 + 2.0 * d2 + 2.0 * d3 + d4) for a, d1, d2, d3, d4 in zip(x, k1, k2, k3, k4)]
        s.setTime(t0 + h)
        put(x)
        s.completedIntegratorStep()
    return x


def main():
    n_sub = 1
    args = []
    for a in sys.argv[1:]:
        if a.startswith("--substeps="):
            n_sub = int(a.split("=", 1)[1])
        else:
            args.append(a)
    fmu, dt, n, inp, outs = args[0], float(args[1]), int(args[2]), args[3], args[4].split(",")
    sets = [a.split("=") for a in args[5:]]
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
    me = md.fmiVersion.startswith("3.") and md.coSimulation is None
    if me:
        s = FMU3Model(guid=md.guid, unzipDirectory=unzipped,
                      modelIdentifier=md.modelExchange.modelIdentifier, instanceName="reference")
        s.instantiate()
        s.enterInitializationMode(startTime=0.0)
        set_, get = s.setFloat64, s.getFloat64
    elif md.fmiVersion.startswith("3."):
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
    if me:
        while s.updateDiscreteStates()[0]:
            pass
        s.enterContinuousTimeMode()
        nx = md.numberOfContinuousStates
        x0 = (fmi3Float64 * nx)()
        s.getContinuousStates(x0, nx)
        x = list(x0)
    print(",".join(repr(v) for v in get(out_vr)))
    for k in range(n):
        set_([vr[inp]], [drive(k)])
        if me:
            x = rk4_period(s, k * dt, dt, x, n_sub)
        else:
            s.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
        print(",".join(repr(v) for v in get(out_vr)))
    s.terminate()
    s.freeInstance()


main()
