/* Every entry point of the FMI 3.0 API as a weak stub that returns fmi3Error (0 for the ones that
   return a pointer): a loader such as fmpy's resolves every symbol, and a test FMU defines only
   what it implements; its own (strong) definitions replace these at link time. Linked into each
   FMI 3 test FMU by tests/test_interop.py's build_c_fmu. */
#define STUB(name) __attribute__((weak)) int name(void) { return 3; /* fmi3Error */ }
#define NULL_STUB(name) __attribute__((weak)) void* name(void) { return 0; }

NULL_STUB(fmi3GetVersion)
NULL_STUB(fmi3InstantiateModelExchange)
NULL_STUB(fmi3InstantiateCoSimulation)
NULL_STUB(fmi3InstantiateScheduledExecution)
__attribute__((weak)) void fmi3FreeInstance(void* instance) { (void)instance; }
STUB(fmi3SetDebugLogging)
STUB(fmi3EnterInitializationMode)
STUB(fmi3ExitInitializationMode)
STUB(fmi3EnterEventMode)
STUB(fmi3Terminate)
STUB(fmi3Reset)
STUB(fmi3GetFloat32) STUB(fmi3GetFloat64) STUB(fmi3GetInt8) STUB(fmi3GetUInt8) STUB(fmi3GetInt16) STUB(fmi3GetUInt16)
STUB(fmi3GetInt32) STUB(fmi3GetUInt32) STUB(fmi3GetInt64) STUB(fmi3GetUInt64) STUB(fmi3GetBoolean) STUB(fmi3GetString)
STUB(fmi3GetBinary) STUB(fmi3GetClock)
STUB(fmi3SetFloat32) STUB(fmi3SetFloat64) STUB(fmi3SetInt8) STUB(fmi3SetUInt8) STUB(fmi3SetInt16) STUB(fmi3SetUInt16)
STUB(fmi3SetInt32) STUB(fmi3SetUInt32) STUB(fmi3SetInt64) STUB(fmi3SetUInt64) STUB(fmi3SetBoolean) STUB(fmi3SetString)
STUB(fmi3SetBinary) STUB(fmi3SetClock)
STUB(fmi3GetNumberOfVariableDependencies) STUB(fmi3GetVariableDependencies)
STUB(fmi3GetFMUState) STUB(fmi3SetFMUState) STUB(fmi3FreeFMUState) STUB(fmi3SerializedFMUStateSize)
STUB(fmi3SerializeFMUState) STUB(fmi3DeserializeFMUState)
STUB(fmi3GetDirectionalDerivative) STUB(fmi3GetAdjointDerivative)
STUB(fmi3EnterConfigurationMode) STUB(fmi3ExitConfigurationMode)
STUB(fmi3GetIntervalDecimal) STUB(fmi3GetIntervalFraction) STUB(fmi3GetShiftDecimal) STUB(fmi3GetShiftFraction)
STUB(fmi3SetIntervalDecimal) STUB(fmi3SetIntervalFraction) STUB(fmi3SetShiftDecimal) STUB(fmi3SetShiftFraction)
STUB(fmi3EvaluateDiscreteStates) STUB(fmi3UpdateDiscreteStates)
STUB(fmi3EnterContinuousTimeMode) STUB(fmi3CompletedIntegratorStep) STUB(fmi3SetTime) STUB(fmi3SetContinuousStates)
STUB(fmi3GetContinuousStateDerivatives) STUB(fmi3GetEventIndicators) STUB(fmi3GetContinuousStates)
STUB(fmi3GetNominalsOfContinuousStates) STUB(fmi3GetNumberOfEventIndicators) STUB(fmi3GetNumberOfContinuousStates)
STUB(fmi3EnterStepMode) STUB(fmi3GetOutputDerivatives) STUB(fmi3DoStep) STUB(fmi3ActivateModelPartition)
