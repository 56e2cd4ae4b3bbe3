// Shared by the native units (plant.cpp, blocks.cpp): the robot of resources/model.txt (written
// by fmus/native.py `model_text`) as a pinocchio model, and the FMI 2.0 functions they refuse.
#pragma once

#include <pinocchio/multibody.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "fmi2Functions.h"
#include "declared.hpp"

namespace mocosim {

// The importer's logger (fmi2CallbackFunctions, copied at instantiation): a unit's refusals and
// failures go through it with their reason, as fmi2Error.
struct Logger {
    fmi2CallbackFunctions cb{};
    std::string name;
    bool on = false;
    void set(const fmi2CallbackFunctions* f, fmi2String instance) {
        if (f && f->logger) { cb = *f; on = true; }
        name = instance ? instance : "";
    }
    fmi2Status error(const std::string& why) const {
        if (on) cb.logger(cb.componentEnvironment, name.c_str(), fmi2Error, "logStatusError", "%s", why.c_str());
        return fmi2Error;
    }
};

// The robot as a unit is or believes it: joints (aligned revolute types where they apply, as
// the URDF parser builds them), inertias, rotor inertia (armature), friction Fv, Fc, Foff.
struct Robot {
    pinocchio::Model model;
    Eigen::VectorXd Fv, Fc, Foff;
    int n = 0;
    pinocchio::FrameIndex ee = 0;  // the end-effector frame (model.txt `ee`), 0 when not given
};

inline bool load_robot(const std::string& dir, Robot& r) {
    std::ifstream f(dir + "/model.txt");
    if (!f) return false;
    std::string tag;
    int n;
    f >> tag >> n;
    r.n = n;
    double gx, gy, gz;
    f >> tag >> gx >> gy >> gz;
    r.model.gravity.linear() << gx, gy, gz;
    for (int j = 0; j < n; j++) {
        int parent;
        double ax, ay, az, px, py, pz, R[9], m, cx, cy, cz, I[6];
        f >> tag >> parent >> ax >> ay >> az >> px >> py >> pz;
        for (double& v : R) f >> v;
        f >> m >> cx >> cy >> cz;
        for (double& v : I) f >> v;
        Eigen::Matrix3d Rm;
        Rm << R[0], R[1], R[2], R[3], R[4], R[5], R[6], R[7], R[8];
        pinocchio::SE3 placement(Rm, Eigen::Vector3d(px, py, pz));
        std::string name = "j" + std::to_string(j + 1);
        pinocchio::JointIndex id;
        if (ax == 1 && ay == 0 && az == 0) id = r.model.addJoint(parent, pinocchio::JointModelRX(), placement, name);
        else if (ax == 0 && ay == 1 && az == 0) id = r.model.addJoint(parent, pinocchio::JointModelRY(), placement, name);
        else if (ax == 0 && ay == 0 && az == 1) id = r.model.addJoint(parent, pinocchio::JointModelRZ(), placement, name);
        else id = r.model.addJoint(parent, pinocchio::JointModelRevoluteUnaligned(Eigen::Vector3d(ax, ay, az)),
                                   placement, name);
        Eigen::Matrix3d Ic;
        Ic << I[0], I[1], I[2], I[1], I[3], I[4], I[2], I[4], I[5];
        r.model.appendBodyToJoint(id, pinocchio::Inertia(m, Eigen::Vector3d(cx, cy, cz), Ic), pinocchio::SE3::Identity());
    }
    auto read = [&](Eigen::VectorXd& v) { v.resize(n); f >> tag; for (int i = 0; i < n; i++) f >> v[i]; };
    Eigen::VectorXd arm;
    read(arm);
    r.model.armature = arm;
    read(r.Fv); read(r.Fc); read(r.Foff);
    if (!f) return false;
    if (f >> tag && tag == "ee") {  // parent joint, translation, rotation (row major) in the joint's frame
        int parent;
        double t[3], R[9];
        f >> parent >> t[0] >> t[1] >> t[2];
        for (double& v : R) f >> v;
        if (!f || parent < 0 || parent > n) return false;
        Eigen::Matrix3d Rm;
        Rm << R[0], R[1], R[2], R[3], R[4], R[5], R[6], R[7], R[8];
        r.ee = r.model.addFrame(pinocchio::Frame("ee", parent, pinocchio::SE3(Rm, Eigen::Vector3d(t[0], t[1], t[2])),
                                                 pinocchio::OP_FRAME));
    }
    return true;
}

// A unit's interface, resources/unit.txt (fmus/native.py `unit_text`, from the Block declaration):
//   kind <block name> / n <joints> / outputs <first output's value reference> /
//   bound <a_1 ... a_n> (laws with an omega tuning: the inertia bound of [14.10]) /
//   start <value of every parameter and input, by value reference> (the modelDescription's starts) /
//   var <name> <offset> <size> for every declared parameter and port, in value-reference order
struct Layout {
    std::string kind;
    int n = 0, size = 0, first_output = -1;
    std::map<std::string, std::pair<int, int>> vars;
    std::vector<double> bound, start;
    int at(Var x) const { return vars.at(VAR_NAMES[(int)x]).first; }
};

inline bool load_layout(const std::string& dir, Layout& L) {
    std::ifstream f(dir + "/unit.txt");
    std::string tag;
    if (!(f >> tag >> L.kind) || tag != "kind" || !(f >> tag >> L.n) || tag != "n" || L.n <= 0) return false;
    while (f >> tag) {
        if (tag == "bound") {
            L.bound.resize(L.n);
            for (double& a : L.bound) f >> a;
        } else if (tag == "outputs") {
            f >> L.first_output;
        } else if (tag == "start") {
            if (L.first_output < 0) return false;
            L.start.resize(L.first_output);
            for (double& v : L.start) f >> v;
        } else if (tag == "var") {
            std::string name;
            int off, size;
            if (!(f >> name >> off >> size) || off < 0 || size < 0) return false;
            L.vars[name] = {off, size};
            L.size = std::max(L.size, off + size);
        } else {
            return false;
        }
    }
    return !f.bad() && L.first_output >= 0 && L.first_output <= L.size && (int)L.start.size() == L.first_output;
}

// the value references and sizes of unit kind k's declared variables (declared.hpp) from its unit.txt:
// every one of them there and no other (false otherwise: the FMU's resources are not this build's
// declaration); the others' slots -1
inline bool declared_slots(Kind k, const Layout& L, int* slot, int* size) {
    for (int i = 0; i < N_VARS; i++) slot[i] = size[i] = -1;
    VarList d = declared_vars(k);
    if ((int)L.vars.size() != d.size) return false;
    for (int i = 0; i < d.size; i++) {
        auto it = L.vars.find(VAR_NAMES[(int)d.vars[i]]);
        if (it == L.vars.end()) return false;
        slot[(int)d.vars[i]] = it->second.first;
        size[(int)d.vars[i]] = it->second.second;
    }
    return true;
}

// n independent N(0, 1) draws for (seed, t in ns), counter-based: the stream of
// controllers/sensing.py `standard_normals` (splitmix64, Box-Muller), draw for draw
inline uint64_t mix(uint64_t z) {
    z += 0x9E3779B97F4A7C15ULL;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}
inline double standard_normal(uint64_t seed, int64_t t_ns, int i) {
    uint64_t key = mix(mix(seed) ^ (uint64_t)t_ns);
    double u1 = ((double)(mix(key + 2 * (uint64_t)i + 1) >> 11) + 0.5) * 0x1.0p-53;
    double u2 = ((double)(mix(key + 2 * (uint64_t)i + 2) >> 11) + 0.5) * 0x1.0p-53;
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

// The folder of an FMU's resources from fmi2Instantiate's URI (file:///...) or path
// The argument type of pinocchio's explicit instantiations (PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION,
// libpinocchio_default): an algorithm called with it links to the library's compiled code, one
// called with an Eigen expression (x.head(n), a VectorXd) is compiled again here, which was most
// of the build's time.
using CRef = Eigen::Ref<const Eigen::VectorXd>;

// Whether `size` bytes hold a header of `header` bytes and then `count` doubles, without overflow
// (a serialized state may come from a crafted checkpoint: 8 count can wrap around 2^64).
inline bool holds_doubles(size_t size, size_t header, size_t count) {
    return size >= header && count <= (size - header) / sizeof(double);
}

inline std::string resource_dir(const char* res) {
    std::string dir(res);
    return dir.rfind("file://", 0) == 0 ? dir.substr(7) : dir;
}

}  // namespace mocosim

// The FMI 2.0 functions every unit of ours answers alike
#define MOCOSIM_FMI2_COMMON                                                                            \
    extern "C" const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }                    \
    extern "C" const char* fmi2GetVersion(void) { return fmi2Version; }                                \
    extern "C" fmi2Status fmi2SetDebugLogging(fmi2Component, fmi2Boolean, size_t, const fmi2String[]) { \
        return fmi2OK;                                                                                  \
    }                                                                                                   \
    extern "C" fmi2Status fmi2EnterInitializationMode(fmi2Component) { return fmi2OK; }                \
    extern "C" fmi2Status fmi2Terminate(fmi2Component) { return fmi2OK; }                              \
    extern "C" fmi2Status fmi2Reset(fmi2Component) { return fmi2Error; }

// The FMI 2.0 functions a co-simulation unit of ours does not support: they return fmi2Error.
#define MOCOSIM_UNSUPPORTED(name, ...) extern "C" fmi2Status name(__VA_ARGS__) { return fmi2Error; }
#define MOCOSIM_UNSUPPORTED_FMI2                                                                          \
    MOCOSIM_UNSUPPORTED(fmi2GetBoolean, fmi2Component, const fmi2ValueReference[], size_t, fmi2Boolean[])    \
    MOCOSIM_UNSUPPORTED(fmi2SetBoolean, fmi2Component, const fmi2ValueReference[], size_t, const fmi2Boolean[]) \
    MOCOSIM_UNSUPPORTED(fmi2GetString, fmi2Component, const fmi2ValueReference[], size_t, fmi2String[])      \
    MOCOSIM_UNSUPPORTED(fmi2SetString, fmi2Component, const fmi2ValueReference[], size_t, const fmi2String[]) \
    MOCOSIM_UNSUPPORTED(fmi2GetDirectionalDerivative, fmi2Component, const fmi2ValueReference[], size_t,     \
                        const fmi2ValueReference[], size_t, const fmi2Real[], fmi2Real[])                   \
    MOCOSIM_UNSUPPORTED(fmi2EnterEventMode, fmi2Component)                                                 \
    MOCOSIM_UNSUPPORTED(fmi2NewDiscreteStates, fmi2Component, fmi2EventInfo*)                              \
    MOCOSIM_UNSUPPORTED(fmi2EnterContinuousTimeMode, fmi2Component)                                        \
    MOCOSIM_UNSUPPORTED(fmi2CompletedIntegratorStep, fmi2Component, fmi2Boolean, fmi2Boolean*, fmi2Boolean*) \
    MOCOSIM_UNSUPPORTED(fmi2SetTime, fmi2Component, fmi2Real)                                              \
    MOCOSIM_UNSUPPORTED(fmi2SetContinuousStates, fmi2Component, const fmi2Real[], size_t)                  \
    MOCOSIM_UNSUPPORTED(fmi2GetDerivatives, fmi2Component, fmi2Real[], size_t)                             \
    MOCOSIM_UNSUPPORTED(fmi2GetEventIndicators, fmi2Component, fmi2Real[], size_t)                         \
    MOCOSIM_UNSUPPORTED(fmi2GetContinuousStates, fmi2Component, fmi2Real[], size_t)                        \
    MOCOSIM_UNSUPPORTED(fmi2GetNominalsOfContinuousStates, fmi2Component, fmi2Real[], size_t)              \
    MOCOSIM_UNSUPPORTED(fmi2SetRealInputDerivatives, fmi2Component, const fmi2ValueReference[], size_t,      \
                        const fmi2Integer[], const fmi2Real[])                                             \
    MOCOSIM_UNSUPPORTED(fmi2GetRealOutputDerivatives, fmi2Component, const fmi2ValueReference[], size_t,     \
                        const fmi2Integer[], fmi2Real[])                                                   \
    MOCOSIM_UNSUPPORTED(fmi2CancelStep, fmi2Component)                                                     \
    MOCOSIM_UNSUPPORTED(fmi2GetStatus, fmi2Component, const fmi2StatusKind, fmi2Status*)                   \
    MOCOSIM_UNSUPPORTED(fmi2GetRealStatus, fmi2Component, const fmi2StatusKind, fmi2Real*)                 \
    MOCOSIM_UNSUPPORTED(fmi2GetIntegerStatus, fmi2Component, const fmi2StatusKind, fmi2Integer*)           \
    MOCOSIM_UNSUPPORTED(fmi2GetBooleanStatus, fmi2Component, const fmi2StatusKind, fmi2Boolean*)           \
    MOCOSIM_UNSUPPORTED(fmi2GetStringStatus, fmi2Component, const fmi2StatusKind, fmi2String*)
