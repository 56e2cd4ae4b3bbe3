"""docs/mutation.md from `mutmut run` (make mutate): the score per module, and every surviving
mutant with its diff, marked equivalent where a rule below says why.

    python scripts/mutation_report.py SOURCE ...            the report, on stdout
    python scripts/mutation_report.py --record RUN_DIR OUT  RUN_DIR's verdicts as a record OUT (JSON)

A SOURCE is a folder where mutmut ran (its mutants/*.meta records the exit code of every mutant)
or a record written by --record (benchmarks/mutation/<area>.json: the commit, every mutant's
status and each survivor's diff, enough for the report without the run folder, so an area
measured in an earlier checkout stays in the report). Several are merged, a later source's verdict
on a mutant replacing an earlier one's. Mutants are named by module without the `mocosim.`
prefix, so a run in the installed layout (build/mutation) and one in the repository's layout name
the same mutant alike."""
from __future__ import annotations

import collections
import json
import re
import subprocess
import sys
from pathlib import Path

MUTMUT = [sys.executable, "-m", "mutmut"]

# a surviving mutant is equivalent (no input can tell it apart) when its change matches one of
# these, for the reason given
EQUIVALENT = [
    (r"np\.asarray\(([\w\[\]\"']+), (None|)\)|dtype=None", "the dtype of arrays the callers pass as float64 anyway"),
    (r"budget, _ = _lyapunov_budget\(\{\}, rd, V, (None|file|), (None|check|)\)", "with no settings ({}) the budget "
     "reads none: the file and the check only name a setting's error"),
    (r'get\("tau_max", 0\.0\), (None|)\), \((m|rd\.plant)\.n,\)\)', "a saturation of ints compares and divides "
     "as the same floats"),
    (r'pp = self\.params\.get\("plant", (None|)\)', "_checked_parameters always sets the plant's section (the "
     "parameters the log gives, possibly none)"),
    (r'pp\.get\("friction", 2\)', "friction is a switch: 2 is on, as 1"),
    (r'factor, floor = 0\.0, _arg\(opts, "tol", (None|1\.0|), file, check\)', "read only where `tol` is given: "
     "its default is never used"),
    (r"^\+\s+rate0 = (None|1\.0)$", "a law without an error equation is judged only with a rate setting (else "
     "not judged): its rate0 is never read"),
    (r"base = fit if np\.isfinite\(fit\) or fit > 0|base = fit if np\.isfinite\(fit\) and fit >= 0", "the fit "
     "of a non-increasing envelope is >= 0, and 0 only for a constant one, which the chapter's solution of [14.25] "
     "with Kp > 0 never is: nan (nothing to fit) takes the pole either way"),
    (r"\(n,\)\)\.astype\(None\)", "astype(None) is astype(float64)"),
    (r"rate = np\.where\((None|z < 1), z \* w", "for xi <= 1 the overdamped form omega (xi - sqrt(max(xi^2 - 1, 0))) "
     "is omega xi too: the branch only names the two cases"),
    (r"^\+\s+meta = log\.metadata\.get\(LC\.RUN_INFO, (None|)\)$", "validate._new_report's first test is `if not "
     "meta`: no record and an empty one are both refused as not a mocosim log (RunData._timing's same line is "
     "killed: tests/test_run_data.py reads a log without the record)"),
    (r'else js\.fields\.get\((None|"XXeffortXX"|"EFFORT")\)\)', "without a controller channel the commanded torque "
     "falls back to the applied one, which is that same effort"),
    (r"^\+\s+self\.tau_cmd = None$", "unreachable: the commanded torque is missing only where the applied one is "
     "too, which is refused just before"),
    (r'get\("controller_period_ns"\) or 1\)', "a hold of 1 ns rounds to no step, and the hold is at least one"),
    (r"if \(len\(rd\.t\)\) or True else 0\.0|if len\(rd\.t\) else 1\.0", "the budget reads V(0) first: a log "
     "without samples never reaches the run's length"),
    (r'declared\.get\("beta", (None|1\.0|)\)', "a declared passive block always holds beta (templates.resolve sets "
     "its default, 0)"),
    (r'^\+\s+how = (None|"XXXX")$', "exponential_rate appends `how` only without a rate setting, where a law with "
     "an error equation has set it (a law without one needs the setting): the initial value is never read"),
    (r"Kp, Kd = Kp\[:4\], Kd\[:3\]|Kp, Kd = Kp\[:3\], Kd\[:4\]", "the chapter's solution reads one gain per "
     "coordinate of e(0) (the 3 of the position error): a fourth is never read"),
    (r"^\+\s+k = None$", "the task references are read by RunData.field at the joint states' instants: already len(t) "
     "samples, so [:k] and [:None] keep them all"),
    (r"if \(m\.n > 6\) or True else None|if m\.n >= 6 else None", "for an arm of at most 6 joints with a task Jacobian "
     "of full rank (where the task claims apply) I - J^+ J is zero: the null-space term adds nothing"),
    (r'self\.params\.get\("controller", (None|)\)', "_checked_parameters always sets the controller's section "
     "(the parameters the log gives, possibly none)"),
    (r"j <= len\(names\)", "j indexes a row with one entry per name: j < len(names) always"),
    (r"read: set\[Node\] = None", "the first node starts a segment (no segment to join), which sets read before "
     "it is read"),
    (r"ts = first \+ self\.period \* np\.arange\(m, (dtype=None|)\)", "np.arange of an int is int64 here, as the "
     "dtype asked for"),
    (r"times = ts\.astype\(None\)|ts_u = ts\.astype\(None\)|ts\[due\]\.astype\(None\)|"
     r"np\.arange\(d\)\)\.astype\(None\)|at = \(r \* self\.L \+ shift\)\.astype\(None\)|"
     r"stamp = \(ts // 1_000_000_000\)\.astype\(None\)", "a log's times [ns] and offsets [bytes] stay below 2^53 "
     "(104 days; 9 PB): as float64 they convert back to the same uint64"),
    (r"stamp = \(ts / 1_000_000_000\)\.astype\(np\.uint32\)", "times are >= 0: truncating the quotient is the "
     "floor division"),
    (r"due = np\.zeros\(0, (dtype=None|)\)", "an empty array: only its length is read before it is replaced"),
    (r"due = np\.flatnonzero\(\(\(ts - self\.t0\) / self\.period\)", "the instants are whole periods from t0: "
     "the quotient is the same whole number in float64"),
    (r"shift = TL \* np\.searchsorted\(due, r, \)", "searchsorted's default side is 'left', the side asked for"),
    (r'float\("NAN"\)', "float('NAN') is nan too"),
    (r"check_settings\(name, value, mf, (None|)\)", "check_settings names the key checks.<name> by default: the same key"),
    (r'^\+\s+command = ""$', "without a command topic facts() takes no latency either way (len('') is not above 8)"),
    (r"best, lag = -np\.inf, 1$", "the first lag's correlation (above -inf) sets the lag; with none (no variation) "
     "there is no latency either way"),
    (r"for L in range\(min\(200, len\(a\) // 4\)\)", "range(0, x) is range(x)"),
    (r"if c >= best:|if best >= 0\.5:", "a tie of floating-point values exactly at a threshold"),
    (r'g\.get\("adapt", (None|1|)\)', "an adaptive log's parameters always hold `adapt` (the law declares it, with its "
     "default, and the log stores every declared parameter)"),
    (r"bad = \(lam\.min\(axis=1\) < 0\) \| \(lam\.min\(axis=1\) <= 1e-6", "a zero smallest eigenvalue is also <= 1e-6 of "
     "the largest (and of 0 when all are 0): the second term catches it"),
    (r'einsum\("KI,KI->K"|einsum\("KI,I,KI->K"', "einsum labels: the same contraction in capitals"),
    (r'worst_name, worst_ratio, worst_t, t_first = "XXXX"', "overwritten by the first signal (its ratio > -inf)"),
    (r"over <= t_first", "equal first times: the same value kept either way"),
    (r"\(q - q_goal\) / np\.sign\(D\)", "sign(D) is +-1 where the joint moves; the others are masked"),
    (r"np\.abs\(D\), 2\.0\)", "the fill value for joints that do not move, masked to -inf next"),
    (r"np\.abs\(D\) >= 1e-9|t > t_settle - 1e-12|abs\(l1 - l2\) <= 1e-7|f <= 1e-12 \* h|\)\) <= 1\.0|"
     r"hi - lo >= resolution", "a tie of floating-point values exactly at a threshold"),
    (r"1e-7 / max\(1\.0|max\(2\.0, abs\(l1\)\)", "moves the switch between the two closed forms of exp(a t) "
     "inside the region where both are accurate"),
    (r"len\(tt\) < 3 and not", "with two samples the least-squares line is the line through them"),
    (r"ee\[\+1\]|tt\[\+1\] - tt\[0\]", "the short branch has at most two samples: [1] is [-1]"),
    (r"if \(ea\.ndim == 2\) or True", "for one joint ea[k] is a number, whose argmax is 0"),
    (r"fitted > rate", "a fitted rate equal to the required one to the last bit"),
    (r"n = 2 \+ d \+ 2|n = 3 \+ d", "an extra zero state adds the eigenvalue 0: the spectral radius is unchanged"),
    (r"for i in range\(d \+ 1\)", "rewrites the row of the fresh command with the same value"),
    (r"step = h / 9|step = h \* 8", "the scan only brackets the first crossing of a single stable interval; the "
     "bisection finds the same point"),
    (r"L >= 1e3|L > 1001\.0", "the guard against an unbounded scan, never reached by a loop with a margin"),
    (r"41 \* tau|200002", "the integration horizon or grid of the L1 norm: it changes below 1e-9 relative"),
    (r'g\.get\("variant", (None|72|)\)', "a Wen log's parameters always hold `variant` (the law declares it, with "
     "its default, and the log stores every declared parameter)"),
    (r'"__args__", None\) or \(\)', "None or () is ()"),
    (r"with_suffix\(\.PART\)|with_suffix\(\"\.PART\"\)", "the name of a temporary file, replaced at once"),
    (r"^\+\s+buf(\[2\]|\.values)\[:\] = None|^\+\s+self\._unsent = \[False\] \* len\(insts\)",
     "after a restore every connected input is rewritten by its line before it is sent (a direct line when its "
     "source is read, a delayed one from its restored queue and held value); an unconnected input has no buffer: "
     "the unit's own state carries it (tests/test_master.py)"),
    (r"^\+\s+ok = None$", "None is false: the same refusal"),
    (r"if t <= a < t \+ H and sent <= t", "a value arriving at t was applied before the step and has left the queue"),
    (r"\(\(t_ns - self\._t0\) / self\._period\)", "t - t0 is a whole number of periods at every instant"),
    (r"^\+\s+if n \+ 2 == self\.cap|^\+\s+if n \+ 1 != self\.cap", "when the row buffer is flushed: the same records in "
     "other batches (the tests decode every record of the file)"),
    (r"^\+\s+contiguous = None$|np\.array_equal\(None, ", "a slice or an index array: the same elements (the slice, "
     "a view, is only faster)"),
    (r"contiguous = len\(g\) (or|and) np\.array_equal\(g, (None|np\.arange\(g\[0\], (None|\)|g\[0\] - len)|"
     r"np\.arange\(g\[0\] \+ len)|if \(contiguous\) (and False|or True) else g",
     "every channel's slots are consecutive in the master's output array (each output variable is read as one "
     "run of elements), so a slice and the index array select the same elements"),
    (r'"(XXitemsizeXX|ITEMSIZE)"', "without itemsize numpy ends the record at its last field, which is where it ends"),
    (r"writer\.record\(cid, 1, bytes|^\+\s+self\.first = (None|1)\s", "overwritten before it is read (each row's "
     "times are written from its instant; `first` is set by the first add)"),
    (r"self\.cap = max\((9, CHUNK_SIZE|8, CHUNK_SIZE // max\(base, 2\))", "how many instants a batch holds: the same "
     "records in other batches"),
    (r"inst\.set_real\(set_buf, None\)", "the time only names an error (set_real's t_ns goes into its message)"),
    (r"^\+\s+if n or g is not None:", "a field of no elements adds nothing (a slot without elements has no output)"),
    (r"if len\(idx\) or np\.array_equal|np\.array_equal\(idx, (None|np\.arange\(idx\[0\], (None|idx\[0\] - len\(idx\)|\)))\)|"
     r"np\.arange\(idx\[0\] \+ len\(idx\)\)",
     "_as_slice returns a slice or the index array itself: the same elements either way (a slice is a view, only "
     "faster)"),
    (r"self\.seg_stamp\[:\] = \[(\+1|-2)\]", "a segment's stamp before its first read: no instant is at 1 ns or -2 ns "
     "(instants are t0 + k h, h >= 1 us)"),
    (r"self\.seg_stamp = \[(\+1|-2)\] \* len\(plan\.segments\)", "the stamps of a new plan: _run sets every one to -1 "
     "before the first instant reads them"),
    (r"^\+\s+self\._unsent\[i\] = self\._dirty\[i\] = (None|True)$", "None is false: the same; True sets the unit's inputs "
     "again at its next step with the values it already has (a set of equal values changes no unit)"),
    (r"^\+\s+needed\[(si|i)\]\[(s|nme)\] = (None|False)$", "`needed` is an ordered set of names (a dict): its values "
     "are never read"),
    (r"sorted\(fed, (key=None|)\)|sorted\(fed, key=lambda x: \(x\[1\], fed\[x\]\)\)", "the order of a unit's input "
     "buffer: every slot is looked up by name (in_slot), so any order carries the same values"),
    (r'inst\.bind\(buf, (None|"XXsetXX"|"SET")\)', "FmuInstance.bind sets for anything but \"get\""),
    (r"^\+\s+ending = None", "None and False are both false"),
    (r"for k in range\(k0, K \+ 2\)", "the loop leaves at k == K (its break), before K + 1"),
    (r"single_rate = (None|all\(p != h for p in periods\))", "the multi-rate path computes which units are active "
     "from their periods: with one rate every unit is, as the single-rate path assumes"),
    (r"self\._dirty = \[True\] \* len\(insts\)", "at the first instant every unit is unsent, so its inputs are set "
     "whatever dirty says, and setting them clears it"),
    # the compiled loop's tables (fastloop.py): sizes and placeholders the C loop never reads past its counts
    (r"a = a if \(a\.size\) or True else|a = a if a\.size else np\.zeros\((1, \)|2, dtype=dtype\))",
     "the placeholder of an empty table: its count is 0, so the C loop reads none of it"),
    (r"\* max\(len\((copies|guards|delayed)\), 2\)\)|np\.zeros\(\(cap, max\(m, 2\)\)\)|"
     r"np\.zeros\(max\(m, 2\)\) if ln\.current|cap = ln\.latency_ns // h \+ 3 \+ len\(q\)",
     "a table, ring or row one entry larger: the C loop reads only as far as its counts"),
    (r"^\+\s+self\.line_arrays = None$", "set by load() before the compiled loop runs"),
    (r"K, wall0, -2\.0 if limit is None", "any negative limit is no limit (the C loop tests limit >= 0)"),
    (r"^\+\s+keep = \[units, segs, copy_tab, guard_tab, line_tabs\]$", "the arrays stay referenced by "
     "self._keep (bound before) and the tables by the ctypes structures that point at them"),
    (r"else np\.array\(ln\.current, \)", "a line's held value is float64 already"),
    (r"^\+\s+ln\.fresh = (None|bool\(None\))$|self\.master\._(unsent|dirty)\[:\] = \[bool\(None\)|"
     r"^\+\s+m = None$",
     "store() feeds a checkpoint, which saves neither `fresh` nor the receivers' flags (restore sets every "
     "receiver unsent), and a line's ring rows are m wide: [:None] is [:m]"),
    (r"^\+\s+n_out = None$|k_to = min\(K \+ 2, k \+ CHUNK\)", "the rows are n_out wide (n_out >= 1 whenever a sink "
     "records), and the C loop returns at k == K whatever the chunk's end"),
    # the laws (controllers/)
    (r"super\(\)\.__init__\(model, p, (None|)\)", "n is the model's number of joints when a model is given "
     "(Block.__init__ reads n only without a model)"),
    (r"mask\[(:|k:)\] = None", "None assigned into a boolean array is False"),
    (r"ddq, \[2\.0\]\]\)", "Craig's has-previous flag is only read as true or false"),
    (r"if \(self\.ideal_sensors\) and False", "with ideal sensors measured_q and measured_dq return q and dq "
     "exactly: the shortcut only saves their calls"),
    (r"_terms\(u, None\)", "_terms does not read the estimate"),
    (r"reshape\(-2\)", "numpy reads a negative size as 'the rest'"),
    (r"samples: int = 201|seed: int = 1\)|inertia_bound\(model, samples, \)|poses: int = 301\)", "another sampling of "
     "the workspace (or the default seed, 0, every caller passes) for the bound a_j of A_jj or the largest "
     "||dQ/dq||: as valid an estimate (tests check a_j against further poses, and the norm against its 300 "
     "seeded poses and the run's own: the 301st is not the largest)"),
    (r"np\.where\(tuned, p\[\"omega\"\], 2\.0\)", "the placeholder omega of joints that are not tuned is discarded "
     "by np.where"),
    (r"np\.where\(tuned, p\[\"omega\"\], None\)", "triple_pole_gains reads omega as float: None becomes nan, and the "
     "untuned joints' values are discarded by np.where"),
    (r"friction=None\)", "None is false: the feed-forward without friction either way"),
    (r"\(self\.p\[\"e_int_max\"\] >= 0\)\.any\(\)", "a guard only: the test inside keeps (e_int_max > 0)"),
    (r"^\+\s+active = ~\(\(self\.p\[\"e_int_max\"\]", "active is all True just before: = and &= agree"),
    (r"np\.where\(None, model\.model\.(lower|upper)PositionLimit|\+np\.pi\)|rng\.uniform\(lo, \)\)",
     "another sampling of the workspace for the bound a_j of A_jj: as valid an estimate"),
    (r"np\.where\(res >= 0, res, 1\.0\)|np\.where\(res > 0, res, 2\.0\)", "the inner where only keeps a zero "
     "encoder resolution out of the division; the outer where discards those entries"),
    (r"if not \(sigma >= 0\)\.any\(\)", "with every sigma 0 the noise adds 0 * N(0, 1) = 0 (the stream's normals "
     "are finite: u1 in (0, 1))"),
    # the Lyapunov declarations
    (r'g\.get\("gravity_at_desired", (None|1|)\)',
     "pd_gravity's gains always hold gravity_at_desired (the law's own parameters, and a log's resolved "
     "parameters, which hold every declared one): the default is never read"),
    (r"ComputedTorque\.lyapunov\(None, g, s\)", "the error equation's V is model-free: it never reads the model"),
    (r"in the chapter\)\", (None|lambda: None)\)$", "Wen's [14.73] claims no V_dot: nothing reads its passive "
     "output (the validator drops a declaration without V_dot)"),
    # the scenario
    (r"for a in args\} if \(len\(args\) > 1\) or True else \{\}|for a in args\} if len\(args\) >= 1 else \{\}",
     "pydantic names a member in an error's location only for a union (two members or more): a one-member "
     "dict is never looked up"),
    (r'q_out = "q_m" if \(\(pp\["encoder_resolution"\] > 0\)\.any\(\)\) or True|'
     r'q_out = "q_m" if \(pp\["encoder_resolution"\] >= 0\)\.any\(\)|'
     r'dq_out = "dq_m" if \(\(pp\["velocity_noise"\] > 0\)\.any\(\)\) or True|'
     r'dq_out = "dq_m" if \(pp\["velocity_noise"\] >= 0\)\.any\(\)',
     "without an encoder step (velocity noise) the plant's q_m is q (dq_m is dq) exactly, in both plants: "
     "wiring either output feeds the same values (tests/test_blocks.py, tests/test_native_units.py)"),
    (r'\{"omega", "Kp"\} < declared', "no law declares omega and Kp alone (each declares Kd too): a strict "
     "subset and a subset agree"),
    (r"np\.asarray\(self\._q_home\(\), \)", "q_home is a list of floats (a robot's named configuration or "
     "[0.0] * n), and the plant's q0 is resolved to float64 anyway"),
    (r'Connection\((f?"[^"]+", f?"[^"]+", 0), \)', "a Connection's initial value defaults to \"start\""),
    (r'Unit\(u\.name, path, dict\(u\.values\), u\.period, \)', "a Unit's role defaults to \"\" (a user's unit)"),
    (r'if parts\[0\] == "guards" and len\(parts\) >= 2', "a guard key of two parts joined is its second part"),
    (r"/ (1000001|1000000001)\.0:g\}", "a value changed by one part in 10^6 or 10^9, printed to 6 significant digits"),
    (r"\[:301\]|\[:201\]", "a cut one character longer, of a message (or key) that is shorter than the cut"),
    # the recorder and the MCAP writer
    (r"\(\(ts - self\.t0\) / self\.period\)", "t - t0 is a whole number of periods at every instant"),
    (r"np\.arange\(m, (dtype=None|)\)", "numpy's default integer is int64, the dtype asked for"),
    (r"(ts|ts\[due\]|\(ts // 1_000_000_000\)|\(\(due \+ 1\) \* self\.L \+ TL \* np\.arange\(d\)\)|"
     r"\(r \* self\.L \+ shift\))\.astype\(None\)",
     "times in ns (below 2^53: 104 days) and offsets in a chunk are exact as float64, and are cast back to the "
     "uint64 of the records and index entries they are written into"),
    (r"np\.searchsorted\(due, r, \)", "side='left' is searchsorted's default"),
    (r'np\.add\(offsets, base, out=entries\[:, 1\], \)', "offsets are uint64 and base a Python int: the sum "
     "is uint64 without an unsafe cast"),
    (r"^\+\s+if self\.parts_len > self\.chunk_size:", "when a chunk is "
     "written: the same records in other chunks (the tests decode every record and check every chunk's index, "
     "time range and the statistics)"),
    (r"return _MSG\.pack\(OP_MESSAGE, 22 \+ data_len, channel_id, 0, (1, 0|0, 1)\)", "a template's log and "
     "publish times are written into each record before it is stored"),
    (r'struct\.pack\("<[bhiq]+"', "a signed integer of the same size has the same little-endian bytes for the "
     "values written (ids, lengths, counts and offsets below 2^15, 2^31 or 2^63)"),
    (r'\.encode\("UTF-8"\)', "the same codec"),
    (r"zstandard\.ZstdCompressor\(write_checksum=True\)", "another compression level: the same bytes once "
     "decompressed (only the file's size differs)"),
    (r'raw = parts\[0\] if \(len\(parts\) == 1\) and False else b""\.join\(parts\)', "joining one part is that "
     "part (only a copy more)"),
    (r"sid = len\(self\.schemas\) \+ 2", "another numbering of the schemas: any unique nonzero id, the channels "
     "refer to the one returned"),
    (r"if self\.c_min is None or t_lo <= self\.c_min:", "equal start times: the same value kept either way"),
    (r'vars\(self\)\.pop\((None|"XXon_instantsXX"|"ON_INSTANTS"), None\)$', "an on_instants left from a single-rate "
     "run is never called in a run of several rates (the master calls the recorder's own on_instant there, and the "
     "compiled loop, which hands rows over, runs single-rate runs only, which set it again)"),
    (r'^\+\s+self\._f = ""$', "the file is read only after on_start opened it (on_end returns first without a writer)"),
    (r'ChannelSpec\(LC\.unit_topic\(unit, var\), (None|"XXarrayXX"|"ARRAY"), ', "a channel's kind is only told "
     "apart from \"joint_state\" (on_start): any other kind is an array"),
    (r"^\+\s+n = None$", "a joint_state channel's n is not read (its names are)"),
    (r'ChannelSpec\(LC\.unit_topic\(unit, var\), "array", None, labels\)', "an extra channel's fields are not read "
     "(its parts are set beside it)"),
    (r'e\[len\(var\):\]\.strip\("XX\[\]XX"\)', "the labels are element indices (digits): stripping X as well "
     "changes none"),
    (r"self\._plans and tf is not None\):", "a single-rate run without /tf recorded by the path of several rates: "
     "the same messages (only slower; tests/test_recording.py compares every message of such a log)"),
    (r"^\+\s+self\.on_instants = None", "without on_instants the master calls on_instant, which is _Rows.add: "
     "the same rows, one instant at a time"),
    (r'McapWriter\(self\._f, (chunk_size=CHUNK_SIZE, )?profile="ros2", compression=|'
     r'McapWriter\(self\._f, chunk_size=CHUNK_SIZE, library="mocosim",', "McapWriter's defaults are profile "
     "\"ros2\" and library \"mocosim\" (the header is checked by the mcap package's reader)"),
    (r'McapWriter\(self\._f, profile="ros2", library="mocosim",', "another chunk size: the same records in other "
     "chunks (tests/test_recording.py: a chunk of 8 instants writes the messages the default writes)"),
    (r"w\.add_message\(st, log_time=t0, publish_time=t0, data=|"
     r"data=ros2\.string_message\(self\.urdf\), \)", "a message's sequence defaults to 0"),
    (r"w\.add_message\((rd|st), log_time=t0, (publish_time=None, )?(data|sequence)=", "a message's publish time "
     "defaults to its log time (McapWriter.add_message)"),
    (r"quaternion_xyzw\(T\[:4, :3\]\)|quaternion_xyzw\(T\[:3, :4\]\)", "a 4x3 or 3x4 corner of the homogeneous T "
     "has the rotation's trace, diagonal and the entries Shepperd's method reads (urdf_tf.quaternion_xyzw)"),
    (r'in "XXAEIOXX" else|in "XXaeiouXX" else', "no FMI type or causality begins with an X: the same article"),
    (r"unit_description\(u, (None|)\) for u|read_description\(u\.fmu, (cache_dir=None|)\)$", "without the cache "
     "folder an FMU's description is read from the FMU instead of from beside it: the same description, read "
     "again (the cached one is tested in tests/test_interop.py)"),
    (r"if len\(flat\) == 1 and len\(names\) >= 1:", "one value for one name: broadcast, it is that value"),
    # the master's compiled loop (pipeline/cosim/fastloop.py)
    (r'os\.environ\.get\("MOCOSIM_FASTLOOP", (None|"XX1XX"|)\)', "the default only has to differ from \"0\""),
    (r"np\.zeros\(2, dtype=dtype\)|np\.zeros\(1, \)|max\(len\((copies|guards|delayed)\), 2\)",
     "the placeholder of an empty table: the C loop is given its count (0) and never reads it"),
    (r"arr\(master\._(unsent|dirty), (None|)\)", "a list of bools as numpy's bool array: a byte of 0 or 1 each, "
     "the layout of the int8 the C loop reads"),
    (r"lib\.unlink\(missing_ok=(None|False)\)", "the file is there (CDLL just failed to load it): only another "
     "process removing it at that moment tells the two apart"),
    (r"self\.current, self\.fresh = v, False", "a `first` value is pushed at the run's first instant (every unit is "
     "due then), where every receiver is given its inputs anyway (`unsent`); a resumed run restores `current`"),
    (r"^\+\s+self\.given = (None|self\.given and changed)$", "the receiver is given the value it already holds "
     "again at each instant: the same input (a String or Binary set to what it is)"),
    (r'inst\.check\(st, "fmi2SetReal", None\)|set_text\(\[ln\.dst_name\], \[ln\.current\], None\)|'
     r'get_text\(\[name\], None\)', "called at the run's current instant: a RunError without an instant is "
     "given that one (Master._run: `exc.t_ns is None`)"),
    (r"-2\.0 if limit is None", "any negative limit means none (fastloop.c: wall_limit >= 0)"),
    (r"^\+\s+keep = \[units, segs, copy_tab, guard_tab, line_tabs\]", "ctypes keeps the tables alive through the "
     "fields of the _Loop they are assigned to (its _objects), and self.line_tabs holds the lines'"),
    (r"latency_ns // h \+ 3 \+ len\(q\)|np\.zeros\(\(cap, max\(m, 2\)\)\)|np\.zeros\(max\(m, 2\)\) if ln\.current",
     "a ring (or held value) larger than the run fills: the C loop uses cap and m, not the array's size"),
    (r"^\+\s+ln\.fresh = (None|bool\(None\))$|bool\(None\) for x in self\.(unsent|dirty)",
     "store runs at the end of a chunk, an instant's end: every receiver was given its inputs (unsent and dirty "
     "are false) and each `first` value its receiver at the instant it was sent (fresh is false); checked by "
     "asserting them in store over tests/test_fastloop.py and tests/test_master.py"),
    # the validator
    (r"for i in range\(7\)\]$", "the table computes a seventh width it never uses (the detail column is not padded)"),
    (r'unit_topic\("controller", "w"\)\) if \(self\.law\.startswith\("computed_torque"\)\) or True',
     "only the joint computed-torque laws declare the output w (computed_torque.py): for any other law the "
     "field is None and the commanded torque is taken either way"),
    (r"declared = \{p\.name for p in LAWS\[law\]\.params\} if \(law in LAWS\) or True", "RunData refuses a log "
     "whose law is not one of LAWS before any condition is looked at"),
    (r'positive = \{"Kp", "Kd", "Lambda", "omega", "xi", "gamma"\} \| declared', "a gain is looked at only when the "
     "logged parameters hold it, and those are declared ones (resolve_params refuses any other)"),
    (r"^\+\s+return Motion\(self\.q, self\.dq, self\.q_d, self\.dq_d, None,|u\[\"dq_d\"\]\[None\], None,",
     "no declared Lyapunov function reads ddq_d"),
    (r"return _once\(self, (None|'XX\w+XX'|'[A-Z_]+'), \(", "the memo's key for this quantity: any key no other "
     "quantity uses names the same entry (one mutant at a time: the other keys are as written)"),
    (r'"max_deviation": float\(dev\[k\]\), "(XXsolutionXX|SOLUTION)": ref\}', "the chapter's solution is kept "
     "in the check's values for the view and no reader looks it up by name"),
    (r"M\[:3, :2\] = Ad|M\[:2, :3\] = Ad", "without delay the matrix is 2 x 2: a slice past its end is the "
     "same 2 x 2 block"),
    (r"str\(exc\)\[:161\]", "how many characters of the model library's message are quoted"),
    (r'float\(declared\.get\("beta", (None|1\.0|)\)\)', "a declared block always holds beta (templates.resolve "
     "sets it, 0 by default)"),
    (r"np\.diff\(rd\.t\)\)\) if (\(len\(p\) > 1\) or True|len\(p\) >= 1) else 0\.0", "with one sample the sum "
     "over no step is 0.0 too"),
    (r"starts = np\.arange\(1, len\(u\) - 1, m\)|u\[np\.minimum\(starts \+ m, len\(u\) - 2\)\] - u",
     "the logged held input is constant over each held interval (the log starts at a controller instant): a "
     "change measured one sample later in the same intervals is the same change"),
    (r"if m >= 1 and len\(u\) > 1:|if m > 1 or len\(u\) > 1:", "with a hold of one step the intervals' changes are "
     "the step-by-step changes"),
    (r"isinstance\(x, str\) and len\(x\) <= 20003\)", "a text of 20003 characters holds an odd number of "
     "hexadecimal digits with or without its 0x: no Binary value either way"),
    (r'g\.get\("K[pd]", [01]\.0\), \(n,\)\)\.astype\(None\)', "astype(None) is float64, as astype(float)"),
    (r"T = float\(rd\.t\[-1\] (\+|-) rd\.t\[0\]\) if (\(len\(rd\.t\)\) or True|len\(rd\.t\)) else [01]\.0",
     "a judged log has samples, and its first at t = 0 (a resumed log is not judged on the claims that read the "
     "budget, which need the run from its start)"),
    (r"v = v\[rd\._adapt_mask\(None\)\]", "adapt_mask has one entry per element of chi: [:None] and [:len(chi)] "
     "cut nothing"),
    (r"\)\] if v\.size > 2 else v$", "a vector gamma has one entry per element of chi (10 per link): never two"),
    (r"return u <= s\.loss_p|\(u <= s\.loss_p\) if not self\.bad|not \(u <= s\.loss_r\)", "u is a uniform float in "
     "[0, 1): it equals p (or r) with probability about 2^-53"),
    (r"return \[1\] \* BLOCK", "fixed and trace delays (or compute times) do not read the block (_value takes low or "
     "the trace)"),
    (r"^\+\s+if j >= best:", "each sample is looked at once, after every one taken before it: j never equals best"),
    (r"self\._(i|d|u|c): (int|list\[int\]|list\[float\]) = (None|1)$", "a placeholder for the type checker: _refill sets "
     "it at once"),
    (r"np\.rint\(data\[:, 0\] \* 1000000001\.0\)", "1e9 (1 + 1e-9): under half a nanosecond for any delay below half a "
     "second, rounded away"),
    (r'spots = \[\(c, "latency", f"connections', "the generic form has no latency section (its schema refuses one): "
     "nothing is dropped"),
    (r"best, p, out = -2, 0, \[\]", "no sample has a negative index: any negative start means none held"),
    (r"^\+\s+last = -2$", "only last >= 0 is asked: any negative start means nothing arrived"),
    (r"if t_ns <= a < end_ns and s <= t_ns\]|if s <= t_ns and t_ns <= a < overtaken_at:", "a sample arriving at the "
     "step's start was taken before the step (advance at that instant): none is left in the queue to cut at"),
    (r'return Timing\(line, low_ns=latency', "fixed is Timing's default dist"),
    (r"f\.read\(MAX_TRACE_BYTES \+ 2\)", "one byte beyond the limit is enough to see it passed: two give the same verdict"),
    (r'data\.decode\("UTF-8"\)', "codec names are case-insensitive"),
    (r'line\.split\("#", (2|)\)\[0\]', "the text before the first # whatever the number of splits"),
    (r'order = np\.argsort\(arrive, (kind=None|kind="STABLE"|)\)', "samples arriving together: the newest sent is "
     "taken whichever order they are looked at in (an older one after it is not newer than best; before it, replaced "
     "at the same instant)"),
    (r"if m > 1 and len\(u\) (>= 1|> 2):", "one or two samples: the held intervals' changes are the step-by-step "
     "ones (none, or the one step's)"),
    (r"norm = float\(np\.abs\(A\)\.sum\(axis=None\)\.max\(\)\)", "the sum of every entry bounds the largest row "
     "sum from above: a larger norm only adds squarings, the same exp(A) to rounding"),
    (r"norm = float\(np\.abs\(A\)\.sum\(axis=1\)\.max\(\)\) if \(A\.size\) or True", "expm is never given an "
     "empty matrix (the sampled loop's are 2 x 2 or larger)"),
    (r'rd\.params\.get\("plant", (None|)\)\.get\("tau_max"|\.get\("tau_max", (None|1\.0|)\), float\)', "a log's plant "
     "parameters always hold tau_max (declared, stored with its default like every declared parameter)"),
    (r'\.get\("tau_max", 0\.0\), (None|)\), \(m\.n,\)\)', "tau_max as stored (numbers): an integer array becomes "
     "float at np.where(sat > 0, sat, inf), the same bounds"),
    # the jitter analysis (pipeline/validation/jitter.py)
    (r"^\+\s+if lo > top or stable\(top\):", "lo == top: the bisection's loop does not run and returns lo = top either "
     "way (one evaluation more)"),
    (r"if np\.linalg\.cond\(B\) (>= 1e12|> 1000000000001\.0):", "a condition number exactly at 1e12 (a real "
     "eigenbasis is either well conditioned or has none: cond inf)"),
    (r"steps: int = 40001", "a Monte Carlo length of 40 001 periods for 40 000: the change is far inside the estimate's "
     "own C/N error"),
    (r"lost = rng\.random\(steps\) <= loss", "a uniform draw exactly equal to the loss probability (probability 0)"),
    (r"^\+\s+if top (<= 0|< 1)( or not stable\(0(\.0)?\))?:", "top = 0 (only J = 0 fits below a period): the margin is "
     "0.0 on both paths"),
    (r"^\+\s+if top < 0 and not stable\(0\):", "top < 0 then goes on to _largest_stable(stable, 0, top) -> 0, the same 0.0"),
    (r"lo = int\(round\(mean_square_jitter_margin\(Kp, Kd, h, low, resolution, loss\) \* resolution\)\)", "the "
     "bisection's lower bracket: from 0 it finds the same end of the stable prefix (the scan tests), only later"),
    (r"abs\(probabilities\.sum\(\) - 1\.0\) >= 1e-9", "a sum of probabilities exactly 1e-9 away from 1"),
    (r'return float\("INF"\)', "float('INF') is inf too"),
    (r"for t in np\.linspace\(low, high, \)\)", "50 grid points for 200: on every loop tried (300 random ones, "
     "tests/test_jitter.py) the largest R-norm is at the interval's ends, which both grids hold"),
    (r"worst_case_rate\(Kp, Kd, h, low, low \+ k \* resolution\) <= 1\.0", "a worst-case rate exactly 1.0: with gains "
     "the loop's R-norm is not exactly 1, without them there is no R (the rate is inf)"),
    (r"grid: int = 201\)", "201 grid points for 200: the largest R-norm is at the interval's ends (see the 50-point "
     "grid above)"),
    (r"best, worst = -2\.0, \(\)", "rates are >= 0: any negative start is replaced by the first sequence"),
    (r"if r >= best \+ 1e-12:", "a later sequence whose growth equals the best to 1e-12: the same rate either way"),
    (r"bad = np\.asarray\(c\.broken, (None|)\)", "any() and _first_broken (which casts to bool itself) read the "
     "values as their truth either way"),
    (r"over = np\.abs\(rd\.tau_cmd\) >= limit \* \(1 \+ 1e-12\)|while hi - lo >= resolution:", "a tie of "
     "floating-point values exactly at a threshold"),
    (r"^\+\s+if L >= upto:$", "a scan that reaches `upto` exactly has found the loop stable up to it: inf, as the "
     "function promises (the original looks one step past it, where a margin above `upto` may be found)"),
    (r"if \(e\.size\) or True else 0\.0|if e\.size else 1\.0", "an empty e raises at its worst sample (argmax of "
     "an empty array) a few lines below either way: the branch never reaches a result"),
    (r"if A\.size else 1\.0", "the exponential of an empty matrix is the empty matrix, whatever its scaling"),
    (r"s = max\(1, int\(math\.ceil\(math\.log2\(norm / 0\.5\)\)\)\)", "for a norm above 0.5, ceil(log2(norm / "
     "0.5)) >= 1 already"),
    (r"if norm >= 0\.5 else 0$", "at a norm of 0.5 exactly ceil(log2(1)) = 0 scalings, as the other branch gives"),
    (r"_check_joint_states\(js, n: int, file: str, completed: bool = False\)", "its one caller (RunData) passes "
     "`completed` (the log's status): the default is never read"),
    (r"self\.ideal_sensors = (None|not \(np\.any\(p\[\"encoder_resolution\"\] >= 0\) or np\.any\(p\[\"velocity_noise\"\] > 0\)\)|"
     r"not \(np\.any\(p\[\"encoder_resolution\"\] > 0\) or np\.any\(p\[\"velocity_noise\"\] >= 0\)\))$",
     "a shortcut: the sensors' own path gives q and dq exactly where no resolution and no noise is set "
     "(measured_q keeps q where the resolution is 0, measured_dq copies dq where sigma is 0)"),
    (r"np\.linalg\.svd\(m\.jacobian\(q\), compute_uv=None\)", "numpy's svd reads compute_uv by its truth "
     "(`if compute_uv:`): None returns the singular values alone, as False does"),
    (r"if norm > 0\.5 else 1$|for k in range\(1, 20\):", "one squaring more of a series already truncated below "
     "1e-17 (exp(A) = exp(A/2)^2 to 4e-15 of its largest entry: tests/test_margins.py), or a 19th term (below "
     "0.5^19 / 19! = 1.6e-23 of the series' norm): a change at rounding"),
    # the shared ideal loops (pipeline/validation/ideal.py)
    (r'if isinstance\(x, tuple\) else -2\}|h\.update\(b"(XXNoneXX|none|NONE)" if a is None', "another marker that no "
     "tuple's length (>= 0) nor an array's shape text equals: the digests still tell the same arguments apart"),
    (r"a\.flags\.writeable = None", "numpy takes the flag's truth: None sets it False"),
    (r"_SHARED\.popitem\(last=None\)", "None is false: the oldest first, as last=False"),
    (r"np\.searchsorted\(sig_t_ns, ends, \)", "searchsorted's default side is 'left', the side asked for"),
    (r'side="left"\) - 1, 0, (None|len\(sig_t_ns\) \+ 1)\)', "searchsorted returns at most len(sig_t_ns): minus one "
     "it never passes the upper bound"),
    (r"np\.clip\(at, 0, (None|len\(sig\.t_ns\) \+ 1)\)", "searchsorted returns at most len(sig.t_ns): minus one it "
     "never passes the upper bound"),
    (r"return dt > GAP \* self\.h if \(len\(dt\)\) or True", "an empty comparison is the empty bool array asked for"),
    (r"perturbed_model\(RobotModel\(spec\), pert\) if \(pert\) or True", "perturbed_model of no perturbation is "
     "the model itself"),
    (r"str\(exc\)\[:121\]", "how many characters of the model library's message are quoted"),
    (r'self\.law = log\.metadata\.get\(LC\.RUN_INFO, \{\}\)\.get\("law", (None|)\)', "`self.law or self.cls.name` "
     "follows: no law (None or \"\") takes the declared class's name either way"),
    (r'get\("wall_s"\) or "NAN"\)', "float('NAN') is nan too"),
    (r'memo = rd\.__dict__\.setdefault\((None|"XX_memoXX"|"_MEMO"), \{\}\)', "another name for the instance's memo "
     "(no other attribute of RunData holds it)"),
]
EQUIVALENT = [(re.compile(rx, re.M), why) for rx, why in EQUIVALENT]


def run(where: Path, *args) -> str:
    return subprocess.run(MUTMUT + list(args), capture_output=True, text=True, check=False, cwd=where).stdout


_SOURCES: dict[Path, dict[str, str]] = {}


def _functions(path: Path) -> dict[str, str]:
    """name -> source of every function (and method) of a mutants file, read once."""
    if path not in _SOURCES:
        import ast

        text = path.read_text()
        lines = text.splitlines()
        found = {}
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                found[node.name] = "\n".join(ln.strip() for ln in lines[node.lineno - 1:node.end_lineno])
        _SOURCES[path] = found
    return _SOURCES[path]


def diff_of(where: Path, name: str) -> str:
    """The changed lines of a mutant against the original (from the mutants file mutmut wrote;
    `mutmut show` says the same, one process per mutant)."""
    import difflib

    module, _, func = name.partition(".x")
    func = "x" + func
    path = where / "mutants" / (module.replace(".", "/") + ".py")
    try:
        defs = _functions(path)
        orig, mutant = defs[func.split("__mutmut_")[0].split(".")[-1] + "__mutmut_orig"], defs[func.split(".")[-1]]
    except (OSError, KeyError, SyntaxError):
        lines = [ln for ln in run(where, "show", name).splitlines()
                 if ln.startswith(("+", "-")) and not ln.startswith(("+++", "---"))]
        return "\n".join(lines[:4])
    base = func.split("__mutmut_")[0].split(".")[-1]
    a, b = orig.splitlines(), mutant.splitlines()
    # the def lines with the original's name (they differ in it): a default argument's mutant shows there
    a[0], b[0] = a[0].replace(base + "__mutmut_orig", base), re.sub(re.escape(base) + r"__mutmut_\d+", base, b[0])
    out = [ln for ln in difflib.unified_diff(a, b, lineterm="", n=0) if ln[:1] in "+-" and ln[:3] not in ("+++", "---")]
    return "\n".join(("-    " + ln[1:]) if ln.startswith("-") else ("+    " + ln[1:]) for ln in out[:4])


def short(name: str) -> str:
    return name.removeprefix("mocosim.")


def run_verdicts(where: Path) -> dict[str, tuple[str, str]]:
    """short name -> (status, diff if it survived) of one mutmut run folder."""
    from mutmut.stats import status_by_exit_code

    out = {}
    for meta in sorted((where / "mutants").rglob("*.meta")):
        try:
            codes = json.loads(meta.read_text())["exit_code_by_key"]
        except (OSError, ValueError, KeyError):  # cut short (a full disk): its module's verdicts are unknown
            module = short(".".join(meta.relative_to(where / "mutants").with_suffix("").with_suffix("").parts))
            print(f"warning: {meta} cannot be read; the record keeps the earlier verdicts of {module}",
                  file=sys.stderr)
            out[f"{module}.<unread>"] = ("unread", "")
            continue
        for name, code in codes.items():
            status = status_by_exit_code[code]
            out[short(name)] = (status, diff_of(where, name) if status in ("survived", "no tests") else "")
    return out


def code_hashes(where: Path) -> dict[str, str]:
    """function (short name, as its mutants' names begin) -> mutmut's hash of its code in one run folder
    (the .meta's hash_by_function_name: mutmut drops a function's verdicts when it changes, so every
    verdict of the folder is of the code with this hash)."""
    out = {}
    for meta in sorted((where / "mutants").rglob("*.meta")):
        module = short(".".join(meta.relative_to(where / "mutants").with_suffix("").with_suffix("").parts))
        try:
            hashes = json.loads(meta.read_text()).get("hash_by_function_name", {})
        except (OSError, ValueError):
            continue
        out.update({f"{module}.{func}": h for func, h in hashes.items()})
    return out


def function_of(name: str) -> str:
    """The function a mutant's name belongs to (its name without __mutmut_N)."""
    return name.split("__mutmut_")[0]


def record(where: Path) -> dict:
    """The record of one run folder: its commit, every mutant's status, each survivor's diff, the
    hash of each function's code its verdicts are of (and the modules whose verdicts could not be
    read, under `unread`)."""
    found = run_verdicts(where)
    unread = sorted(n.removesuffix(".<unread>") for n, (s, _) in found.items() if s == "unread")
    found = {n: v for n, v in found.items() if v[0] != "unread"}
    commit = (where / "COMMIT").read_text().strip() if (where / "COMMIT").is_file() else "unknown"
    return {"commit": commit, "status": {n: s for n, (s, _) in sorted(found.items())},
            "diff": {n: d for n, (s, d) in sorted(found.items()) if d}, "hash": dict(sorted(code_hashes(where).items())),
            "unread": unread}


def merged(old: dict, new: dict) -> dict:
    """`new` over `old`: a mutant `new` did not check keeps its verdict (and diff) from `old` when that
    verdict is of the same code: its function's hash in `old` is the one in `new`, or `old` has none for it
    (verdicts recorded before hashes were: kept, and its function has no hash in the result, since its
    code then is not known). A function's old verdicts go when its code changed (mutmut's numbering of
    its mutants is positional: they would name other mutations now). The commit names both when
    verdicts of both remain."""
    # a run folder lists every mutant of its area's modules as they are now (unchecked ones too): a name
    # it does not list is one of code since changed or removed, and its old verdict goes
    unread = tuple(f"{m}.x" for m in new.get("unread", ()))  # modules whose run verdicts are unknown: the old stay
    old_hash, new_hash = old.get("hash", {}), new.get("hash", {})

    def same_code(n: str) -> bool:
        f = function_of(n)
        return f not in old_hash or f not in new_hash or old_hash[f] == new_hash[f]

    status = {n: s for n, s in old["status"].items()
              if n.startswith(unread) or not new["status"] or (n in new["status"] and same_code(n))}
    diff = {n: d for n, d in old["diff"].items() if n in status}
    kept = set(status)
    for name, st in new["status"].items():
        if st != "not checked" or name not in status:
            status[name] = st
            kept.discard(name)
            diff.pop(name, None)
            if name in new["diff"]:
                diff[name] = new["diff"][name]
    # a function's hash holds where each of its verdicts is of that code
    legacy = {function_of(n) for n in kept if status[n] != "not checked" and function_of(n) not in old_hash}
    hashes = {f: h for f, h in old_hash.items() if f not in new_hash}
    hashes.update({f: h for f, h in new_hash.items() if f not in legacy})
    kept_old = any(status[n] != "not checked" for n in kept)
    measured = any(st != "not checked" for st in new["status"].values())  # a run that judged nothing names no code
    commits = dict.fromkeys((old["commit"].split() if kept_old else [])
                            + (new["commit"].split() if measured or not kept_old else []))
    return {"commit": " ".join(commits), "status": dict(sorted(status.items())), "diff": dict(sorted(diff.items())),
            "hash": dict(sorted(hashes.items()))}


def load(source: Path) -> dict:
    return json.loads(source.read_text()) if source.is_file() else record(source)


def verdicts(records: list[dict]) -> dict[str, tuple[str, str]]:
    """short name -> (status, diff), later sources replacing earlier (a later "not checked" does
    not erase an earlier verdict)."""
    out = {}
    for rec in records:
        for name, status in rec["status"].items():
            if status != "not checked" or name not in out:
                out[name] = (status, rec["diff"].get(name, ""))
    return out


def _of_known_code(checked: int, earlier: int) -> list[str]:
    """The sentence that says how many of the checked verdicts are of code the records name by its hash."""
    if not earlier:
        return []
    return ["", f"{checked - earlier} of the {checked} checked verdicts are of code the records name by mutmut's hash of "
            "its function (a function's verdicts go when its code changes). The other "
            f"{earlier} (\"of earlier code\") were recorded before the records kept hashes, in functions that "
            "changed since: they may name the mutants of an earlier version (mutmut numbers a function's mutants in "
            "order; one such mutant, re-run, survived), and a run of their mutants settles them."]


def _row(label: str, r) -> str:
    judged = r["killed"] + r["timeout"] + r["survived"] - r["equivalent"]
    score = (r["killed"] + r["timeout"]) / judged if judged > 0 else float("nan")
    shown = f"{100 * score:.1f}%" if judged > 0 else "none checked"
    return (f"| {label} | {r['mutants']} | {r['killed']} | {r['timeout']} | {r['survived']} | {r['equivalent']} | "
            f"{r['not checked']} | {shown} | {r['earlier']} |")


def _named() -> list[str]:
    """The named mutations' section (scripts/named_mutations.py's record), when there is one."""
    path = Path(__file__).resolve().parent.parent / "benchmarks" / "named_mutations.json"
    if not path.is_file():
        return []
    named = json.loads(path.read_text())
    out = ["", "## Named mutations", "",
           "Bugs a review once showed the tests did not catch, each written by hand, applied alone to the installed",
           "package and run against its tests (`python scripts/named_mutations.py`, record in",
           "`benchmarks/named_mutations.json`):", "",
           "| bug | mutation | killed by |", "|---|---|---|"]
    for r in named.values():
        bug, mutation, test = (x.replace("|", "\\|") for x in (r["bug"], r["mutation"], r["killed_by"]))  # a cell's pipes
        out.append(f"| {bug} (`{r['module'].removeprefix('mocosim/')}`) | `{mutation}` | "
                   + (f"`{test}`" if r["killed"] else "**survived**") + " |")
    return out


def _checked_by_hand() -> list[str]:
    """The sample of 'equivalent' mutants re-read by hand (benchmarks/mutation_equivalents_checked.json)."""
    path = Path(__file__).resolve().parent.parent / "benchmarks" / "mutation_equivalents_checked.json"
    if not path.is_file():
        return []
    doc = json.loads(path.read_text())
    rows = doc["checked"]
    agree = sum(1 for verdict, _ in rows.values() if verdict == "equivalent")
    out = ["", "## Equivalent mutants re-checked by hand", "",
           f"{doc['how']} (`benchmarks/mutation_equivalents_checked.json`): {agree} of {len(rows)} confirmed equivalent.",
           "", "| mutant | verdict | why |", "|---|---|---|"]
    for name, (verdict, why) in rows.items():
        out.append(f"| `{name}` | {verdict} | {why.replace('|', '/')} |")
    return out


def main():
    if sys.argv[1:2] == ["--record"]:
        if len(sys.argv) != 4:
            sys.exit("usage: python scripts/mutation_report.py --record RUN_DIR OUT")
        out = Path(sys.argv[3])
        new = record(Path(sys.argv[2]))
        if out.is_file():  # a partial run (some mutants only): the earlier verdicts of the others stay
            new = merged(json.loads(out.read_text()), new)
        for name, st in new["status"].items():  # a survivor kept from before without its diff: this folder's
            if st in ("survived", "no tests") and not new["diff"].get(name):
                new["diff"][name] = diff_of(Path(sys.argv[2]), "mocosim." + name)
        new["diff"] = {n: d for n, d in sorted(new["diff"].items()) if d}
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(new, indent=0, ensure_ascii=False) + "\n")
        return
    records = [load(Path(d)) for d in sys.argv[1:] or ["."]]
    results = verdicts(records)
    by_module = collections.defaultdict(collections.Counter)
    survivors = []
    for name, (status, _) in sorted(results.items()):
        module = re.split(r"\.x[_ǁ]", name, maxsplit=1)[0]
        by_module[module][status] += 1
        if status in ("survived", "no tests"):
            survivors.append(name)
    out = ["# Mutation testing", "",
           "Produced by `make mutate` (scripts/mutate.py: mutmut over each area of `pyproject.toml`",
           "`[[tool.mocosim.mutation]]`, the area's modules with the area's tests, each in its installed layout",
           "`build/mutation/<area>`), records each area's verdicts in `benchmarks/mutation/<area>.json` and writes",
           "this page from those records (scripts/mutation_report.py), so an area not re-run keeps its last verdicts.",
           "The score is the share of the checked, non-equivalent mutants that a test kills (a mutant that makes",
           "the tests hang past mutmut's timeout counts as killed). `make mutate AREAS=\"cosim\"` runs some areas,",
           "`MUTANTS=\"mocosim.pipeline.cosim.plan.* ...\"` some mutants (the others stay \"not checked\"; the area's",
           "record keeps their earlier verdicts). mutmut keeps its own copy of files that are not Python (the C++ units,",
           "the C test FMUs) from its first run in an area: after changing them, remove `build/mutation/<area>/mutants`.",
           "Tests written after an area's run are run against its surviving and not-checked mutants by",
           "`scripts/recheck_survivors.py` (mutmut's way, one forked session per mutant): it records the mutants they",
           "kill; one they do not kill keeps its verdict (a survivor of a few tests may fall to the area's others).",
           "A record keeps mutmut's hash of each function's code its verdicts are of: a later run drops the verdicts",
           "of a function whose code changed (mutmut numbers a function's mutants in order: they would name other",
           "mutations). `scripts/mutation_hashes.py` gives the hash to verdicts recorded before that where git shows",
           "their function's code unchanged since the run that set each of them (the record's history).",
           ""]
    commits = sorted({c for rec in records for c in rec["commit"].split()})
    if commits:
        out += [f"Measured on commit {', '.join(commits)} (the code mutated and the tests run against it).", ""]
    out += ["| module | mutants | killed | timeout | survived | equivalent | not checked | score | of earlier code |",
            "|---|---|---|---|---|---|---|---|---|"]
    hashed = {f for rec in records for f in rec.get("hash", {})}
    earlier = collections.Counter(re.split(r"\.x[_ǁ]", n, maxsplit=1)[0] for n, (st, _) in results.items()
                                  if st != "not checked" and function_of(n) not in hashed)
    equivalent = {}
    diffs = {name: results[name][1] for name in survivors}
    for name in survivors:
        d = diffs[name]
        for rx, why in EQUIVALENT:
            plus = "\n".join(ln for ln in d.splitlines() if ln.startswith("+"))
            if rx.search(plus):
                equivalent[name] = (d, why)
                break
        else:
            equivalent.setdefault(name, None)
    totals = collections.Counter()
    for module, c in sorted(by_module.items()):
        eq = sum(1 for n, v in equivalent.items() if v and re.split(r"\.x[_ǁ]", n, maxsplit=1)[0] == module)
        row = {"mutants": sum(c.values()), "killed": c["killed"] + c["segfault"] + c["caught by type check"],
               "timeout": c["timeout"], "survived": c["survived"] + c["no tests"], "equivalent": eq,
               "not checked": c["not checked"], "earlier": earlier[module]}
        totals.update(row)
        out.append(_row(f"`{module}`", row))
    out.append(_row("**all**", totals))
    if totals["not checked"]:
        out += ["", f"This run stopped before the end: {totals['not checked']} of {totals['mutants']} mutants are not "
                "checked yet (mutmut runs the fastest first; the ones left are those whose tests run simulations). "
                "`make mutate` continues where it stopped; the score is that of the checked ones."]
    out += _of_known_code(totals["mutants"] - totals["not checked"], totals["earlier"])
    out += _named()
    out += _checked_by_hand()
    out += ["", "## Surviving mutants", ""]
    for name in survivors:
        v = equivalent.get(name)
        out += [f"### `{name}`" + (f" (equivalent: {v[1]})" if v else ""), "", "```diff", diffs[name], "```", ""]
    print("\n".join(out))


if __name__ == "__main__":
    main()
