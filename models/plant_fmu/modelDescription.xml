<?xml version="1.0" encoding="UTF-8"?>
<!-- Template: fmu_build.py substitutes @MODEL_IDENTIFIER@ and @GUID@ (from config.h). Value references: see config.h. -->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="@MODEL_IDENTIFIER@"
  guid="@GUID@"
  description="mrpquad rigid-body quadrotor plant, eq (6): states p, v, q, w; inputs T, tau; fixed-step RK4 in doStep (Co-Simulation) and derivatives (Model Exchange)"
  generationTool="mrpquad_models.fmu_build"
  version="1.0"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">

  <ModelExchange
    modelIdentifier="@MODEL_IDENTIFIER@"
    completedIntegratorStepNotNeeded="true"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="quadrotor_model.c"/>
      <File name="fmi2_glue.c"/>
    </SourceFiles>
  </ModelExchange>

  <CoSimulation
    modelIdentifier="@MODEL_IDENTIFIER@"
    canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="false"
    canNotUseMemoryManagementFunctions="true"
    maxOutputDerivativeOrder="0"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="quadrotor_model.c"/>
      <File name="fmi2_glue.c"/>
    </SourceFiles>
  </CoSimulation>

  <UnitDefinitions>
    <Unit name="m">
      <BaseUnit m="1"/>
    </Unit>
    <Unit name="m/s">
      <BaseUnit m="1" s="-1"/>
    </Unit>
    <Unit name="m/s2">
      <BaseUnit m="1" s="-2"/>
    </Unit>
    <Unit name="rad/s">
      <BaseUnit rad="1" s="-1"/>
    </Unit>
    <Unit name="rad/s2">
      <BaseUnit rad="1" s="-2"/>
    </Unit>
    <Unit name="1/s">
      <BaseUnit s="-1"/>
    </Unit>
    <Unit name="N">
      <BaseUnit kg="1" m="1" s="-2"/>
    </Unit>
    <Unit name="N.m">
      <BaseUnit kg="1" m="2" s="-2"/>
    </Unit>
    <Unit name="kg">
      <BaseUnit kg="1"/>
    </Unit>
    <Unit name="kg.m2">
      <BaseUnit kg="1" m="2"/>
    </Unit>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logStatusWarning" description="Warnings (always logged)"/>
    <Category name="logStatusDiscard" description="Rejected steps / non-finite results (always logged)"/>
    <Category name="logStatusError" description="Errors, e.g. invalid parameters or inputs (always logged)"/>
    <Category name="logStatusFatal" description="Fatal errors (always logged)"/>
    <Category name="logAll" description="Debug messages (only with debug logging on)"/>
  </LogCategories>

  <DefaultExperiment startTime="0.0" stopTime="1.0" stepSize="0.01"/>

  <ModelVariables>
    <!-- 1 -->
    <ScalarVariable name="p[1]" valueReference="0" description="Position x (inertial frame, z up); continuous state x[0]; Python contract p[0]" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 2 -->
    <ScalarVariable name="p[2]" valueReference="1" description="Position y (inertial frame, z up); continuous state x[1]; Python contract p[1]" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 3 -->
    <ScalarVariable name="p[3]" valueReference="2" description="Position z (inertial frame, z up); continuous state x[2]; Python contract p[2]" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 4 -->
    <ScalarVariable name="v[1]" valueReference="3" description="Velocity x (inertial frame); continuous state x[3]; Python contract v[0]" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 5 -->
    <ScalarVariable name="v[2]" valueReference="4" description="Velocity y (inertial frame); continuous state x[4]; Python contract v[1]" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 6 -->
    <ScalarVariable name="v[3]" valueReference="5" description="Velocity z (inertial frame); continuous state x[5]; Python contract v[2]" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 7 -->
    <ScalarVariable name="q[1]" valueReference="26" description="Attitude quaternion body-&gt;inertial (Hamilton, scalar first), scalar part: q_state[1]/|q_state|; Python contract q[0]" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- 8 -->
    <ScalarVariable name="q[2]" valueReference="27" description="Attitude quaternion body-&gt;inertial (Hamilton, scalar first), vector part x: q_state[2]/|q_state|; Python contract q[1]" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- 9 -->
    <ScalarVariable name="q[3]" valueReference="28" description="Attitude quaternion body-&gt;inertial (Hamilton, scalar first), vector part y: q_state[3]/|q_state|; Python contract q[2]" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- 10 -->
    <ScalarVariable name="q[4]" valueReference="29" description="Attitude quaternion body-&gt;inertial (Hamilton, scalar first), vector part z: q_state[4]/|q_state|; Python contract q[3]" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- 11 -->
    <ScalarVariable name="w[1]" valueReference="10" description="Angular velocity about body x axis (body frame); continuous state x[10]; Python contract w[0]" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 12 -->
    <ScalarVariable name="w[2]" valueReference="11" description="Angular velocity about body y axis (body frame); continuous state x[11]; Python contract w[1]" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 13 -->
    <ScalarVariable name="w[3]" valueReference="12" description="Angular velocity about body z axis (body frame); continuous state x[12]; Python contract w[2]" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 14 -->
    <ScalarVariable name="q_state[1]" valueReference="6" description="Quaternion state, scalar part, not normalised (norm kept near 1 by k_norm); continuous state x[6]" causality="local" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- 15 -->
    <ScalarVariable name="q_state[2]" valueReference="7" description="Quaternion state, vector part x, not normalised (norm kept near 1 by k_norm); continuous state x[7]" causality="local" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- 16 -->
    <ScalarVariable name="q_state[3]" valueReference="8" description="Quaternion state, vector part y, not normalised (norm kept near 1 by k_norm); continuous state x[8]" causality="local" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- 17 -->
    <ScalarVariable name="q_state[4]" valueReference="9" description="Quaternion state, vector part z, not normalised (norm kept near 1 by k_norm); continuous state x[9]" causality="local" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- 18 -->
    <ScalarVariable name="der(p[1])" valueReference="13" description="Velocity (time derivative of p[1])" causality="local" variability="continuous" initial="calculated">
      <Real unit="m/s" derivative="1"/>
    </ScalarVariable>
    <!-- 19 -->
    <ScalarVariable name="der(p[2])" valueReference="14" description="Velocity (time derivative of p[2])" causality="local" variability="continuous" initial="calculated">
      <Real unit="m/s" derivative="2"/>
    </ScalarVariable>
    <!-- 20 -->
    <ScalarVariable name="der(p[3])" valueReference="15" description="Velocity (time derivative of p[3])" causality="local" variability="continuous" initial="calculated">
      <Real unit="m/s" derivative="3"/>
    </ScalarVariable>
    <!-- 21 -->
    <ScalarVariable name="der(v[1])" valueReference="16" description="Acceleration (time derivative of v[1]), eq (6a)" causality="local" variability="continuous" initial="calculated">
      <Real unit="m/s2" derivative="4"/>
    </ScalarVariable>
    <!-- 22 -->
    <ScalarVariable name="der(v[2])" valueReference="17" description="Acceleration (time derivative of v[2]), eq (6a)" causality="local" variability="continuous" initial="calculated">
      <Real unit="m/s2" derivative="5"/>
    </ScalarVariable>
    <!-- 23 -->
    <ScalarVariable name="der(v[3])" valueReference="18" description="Acceleration (time derivative of v[3]), eq (6a)" causality="local" variability="continuous" initial="calculated">
      <Real unit="m/s2" derivative="6"/>
    </ScalarVariable>
    <!-- 24 -->
    <ScalarVariable name="der(q_state[1])" valueReference="19" description="Time derivative of q_state[1]: 0.5 q (x) (0, w) - k_norm (|q|^2 - 1) q" causality="local" variability="continuous" initial="calculated">
      <Real unit="1/s" derivative="14"/>
    </ScalarVariable>
    <!-- 25 -->
    <ScalarVariable name="der(q_state[2])" valueReference="20" description="Time derivative of q_state[2]: 0.5 q (x) (0, w) - k_norm (|q|^2 - 1) q" causality="local" variability="continuous" initial="calculated">
      <Real unit="1/s" derivative="15"/>
    </ScalarVariable>
    <!-- 26 -->
    <ScalarVariable name="der(q_state[3])" valueReference="21" description="Time derivative of q_state[3]: 0.5 q (x) (0, w) - k_norm (|q|^2 - 1) q" causality="local" variability="continuous" initial="calculated">
      <Real unit="1/s" derivative="16"/>
    </ScalarVariable>
    <!-- 27 -->
    <ScalarVariable name="der(q_state[4])" valueReference="22" description="Time derivative of q_state[4]: 0.5 q (x) (0, w) - k_norm (|q|^2 - 1) q" causality="local" variability="continuous" initial="calculated">
      <Real unit="1/s" derivative="17"/>
    </ScalarVariable>
    <!-- 28 -->
    <ScalarVariable name="der(w[1])" valueReference="23" description="Angular acceleration (time derivative of w[1]), eq (6b)" causality="local" variability="continuous" initial="calculated">
      <Real unit="rad/s2" derivative="11"/>
    </ScalarVariable>
    <!-- 29 -->
    <ScalarVariable name="der(w[2])" valueReference="24" description="Angular acceleration (time derivative of w[2]), eq (6b)" causality="local" variability="continuous" initial="calculated">
      <Real unit="rad/s2" derivative="12"/>
    </ScalarVariable>
    <!-- 30 -->
    <ScalarVariable name="der(w[3])" valueReference="25" description="Angular acceleration (time derivative of w[3]), eq (6b)" causality="local" variability="continuous" initial="calculated">
      <Real unit="rad/s2" derivative="13"/>
    </ScalarVariable>
    <!-- 31 -->
    <ScalarVariable name="T" valueReference="30" description="Total thrust along the body z axis, held over each communication step (start: hover thrust m g for the default m, g)" causality="input" variability="continuous">
      <Real unit="N" start="4.5126" min="-1e6" max="1e6"/>
    </ScalarVariable>
    <!-- 32 -->
    <ScalarVariable name="tau[1]" valueReference="31" description="Body torque about body x axis, held over each communication step; Python contract tau[0]" causality="input" variability="continuous">
      <Real unit="N.m" start="0.0" min="-1e6" max="1e6"/>
    </ScalarVariable>
    <!-- 33 -->
    <ScalarVariable name="tau[2]" valueReference="32" description="Body torque about body y axis, held over each communication step; Python contract tau[1]" causality="input" variability="continuous">
      <Real unit="N.m" start="0.0" min="-1e6" max="1e6"/>
    </ScalarVariable>
    <!-- 34 -->
    <ScalarVariable name="tau[3]" valueReference="33" description="Body torque about body z axis, held over each communication step; Python contract tau[2]" causality="input" variability="continuous">
      <Real unit="N.m" start="0.0" min="-1e6" max="1e6"/>
    </ScalarVariable>
    <!-- 35 -->
    <ScalarVariable name="m" valueReference="34" description="Mass (&gt; 0)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg" start="0.46"/>
    </ScalarVariable>
    <!-- 36 -->
    <ScalarVariable name="Jxx" valueReference="35" description="Inertia tensor entry J_xx (body frame); J must be symmetric positive definite" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" start="0.00224"/>
    </ScalarVariable>
    <!-- 37 -->
    <ScalarVariable name="Jyy" valueReference="36" description="Inertia tensor entry J_yy (body frame); J must be symmetric positive definite" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" start="0.0029"/>
    </ScalarVariable>
    <!-- 38 -->
    <ScalarVariable name="Jzz" valueReference="37" description="Inertia tensor entry J_zz (body frame); J must be symmetric positive definite" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" start="0.0053"/>
    </ScalarVariable>
    <!-- 39 -->
    <ScalarVariable name="Jxy" valueReference="38" description="Inertia tensor entry J_xy = J_yx (body frame); J must be symmetric positive definite" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" start="0.0"/>
    </ScalarVariable>
    <!-- 40 -->
    <ScalarVariable name="Jxz" valueReference="39" description="Inertia tensor entry J_xz = J_zx (body frame); J must be symmetric positive definite" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" start="0.0"/>
    </ScalarVariable>
    <!-- 41 -->
    <ScalarVariable name="Jyz" valueReference="40" description="Inertia tensor entry J_yz = J_zy (body frame); J must be symmetric positive definite" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" start="0.0"/>
    </ScalarVariable>
    <!-- 42 -->
    <ScalarVariable name="g" valueReference="41" description="Gravitational acceleration (&gt; 0)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/s2" start="9.81"/>
    </ScalarVariable>
    <!-- 43 -->
    <ScalarVariable name="k_norm" valueReference="42" description="Quaternion norm-stabiliser gain (&gt;= 0); adds a stable norm mode at -2 k_norm" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1/s" start="1.0"/>
    </ScalarVariable>
    <!-- 44 -->
    <ScalarVariable name="substeps" valueReference="56" description="Number of fixed RK4 steps of h/substeps per doStep (1 .. 100000), inputs held" causality="parameter" variability="fixed" initial="exact">
      <Integer start="10" min="1" max="100000"/>
    </ScalarVariable>
    <!-- 45 -->
    <ScalarVariable name="p0[1]" valueReference="43" description="Initial value of p[1] (used as given; q0 must be nonzero and should be a unit quaternion)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- 46 -->
    <ScalarVariable name="p0[2]" valueReference="44" description="Initial value of p[2] (used as given; q0 must be nonzero and should be a unit quaternion)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- 47 -->
    <ScalarVariable name="p0[3]" valueReference="45" description="Initial value of p[3] (used as given; q0 must be nonzero and should be a unit quaternion)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- 48 -->
    <ScalarVariable name="v0[1]" valueReference="46" description="Initial value of v[1] (used as given; q0 must be nonzero and should be a unit quaternion)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <!-- 49 -->
    <ScalarVariable name="v0[2]" valueReference="47" description="Initial value of v[2] (used as given; q0 must be nonzero and should be a unit quaternion)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <!-- 50 -->
    <ScalarVariable name="v0[3]" valueReference="48" description="Initial value of v[3] (used as given; q0 must be nonzero and should be a unit quaternion)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <!-- 51 -->
    <ScalarVariable name="q0[1]" valueReference="49" description="Initial value of q_state[1] (used as given; q0 must be nonzero and should be a unit quaternion)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.0"/>
    </ScalarVariable>
    <!-- 52 -->
    <ScalarVariable name="q0[2]" valueReference="50" description="Initial value of q_state[2] (used as given; q0 must be nonzero and should be a unit quaternion)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- 53 -->
    <ScalarVariable name="q0[3]" valueReference="51" description="Initial value of q_state[3] (used as given; q0 must be nonzero and should be a unit quaternion)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- 54 -->
    <ScalarVariable name="q0[4]" valueReference="52" description="Initial value of q_state[4] (used as given; q0 must be nonzero and should be a unit quaternion)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- 55 -->
    <ScalarVariable name="w0[1]" valueReference="53" description="Initial value of w[1] (used as given; q0 must be nonzero and should be a unit quaternion)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="0.0"/>
    </ScalarVariable>
    <!-- 56 -->
    <ScalarVariable name="w0[2]" valueReference="54" description="Initial value of w[2] (used as given; q0 must be nonzero and should be a unit quaternion)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="0.0"/>
    </ScalarVariable>
    <!-- 57 -->
    <ScalarVariable name="w0[3]" valueReference="55" description="Initial value of w[3] (used as given; q0 must be nonzero and should be a unit quaternion)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="0.0"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies="1"/>
      <Unknown index="2" dependencies="2"/>
      <Unknown index="3" dependencies="3"/>
      <Unknown index="4" dependencies="4"/>
      <Unknown index="5" dependencies="5"/>
      <Unknown index="6" dependencies="6"/>
      <Unknown index="7" dependencies="14 15 16 17"/>
      <Unknown index="8" dependencies="14 15 16 17"/>
      <Unknown index="9" dependencies="14 15 16 17"/>
      <Unknown index="10" dependencies="14 15 16 17"/>
      <Unknown index="11" dependencies="11"/>
      <Unknown index="12" dependencies="12"/>
      <Unknown index="13" dependencies="13"/>
    </Outputs>
    <Derivatives>
      <Unknown index="18" dependencies="4"/>
      <Unknown index="19" dependencies="5"/>
      <Unknown index="20" dependencies="6"/>
      <Unknown index="21" dependencies="14 15 16 17 31"/>
      <Unknown index="22" dependencies="14 15 16 17 31"/>
      <Unknown index="23" dependencies="14 15 16 17 31"/>
      <Unknown index="24" dependencies="11 12 13 14 15 16 17"/>
      <Unknown index="25" dependencies="11 12 13 14 15 16 17"/>
      <Unknown index="26" dependencies="11 12 13 14 15 16 17"/>
      <Unknown index="27" dependencies="11 12 13 14 15 16 17"/>
      <Unknown index="28" dependencies="11 12 13 32 33 34"/>
      <Unknown index="29" dependencies="11 12 13 32 33 34"/>
      <Unknown index="30" dependencies="11 12 13 32 33 34"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="1" dependencies="45"/>
      <Unknown index="2" dependencies="46"/>
      <Unknown index="3" dependencies="47"/>
      <Unknown index="4" dependencies="48"/>
      <Unknown index="5" dependencies="49"/>
      <Unknown index="6" dependencies="50"/>
      <Unknown index="7" dependencies="51 52 53 54"/>
      <Unknown index="8" dependencies="51 52 53 54"/>
      <Unknown index="9" dependencies="51 52 53 54"/>
      <Unknown index="10" dependencies="51 52 53 54"/>
      <Unknown index="11" dependencies="55"/>
      <Unknown index="12" dependencies="56"/>
      <Unknown index="13" dependencies="57"/>
      <Unknown index="14" dependencies="51"/>
      <Unknown index="15" dependencies="52"/>
      <Unknown index="16" dependencies="53"/>
      <Unknown index="17" dependencies="54"/>
      <Unknown index="18" dependencies="48"/>
      <Unknown index="19" dependencies="49"/>
      <Unknown index="20" dependencies="50"/>
      <Unknown index="21" dependencies="31 35 51 52 53 54"/>
      <Unknown index="22" dependencies="31 35 51 52 53 54"/>
      <Unknown index="23" dependencies="31 35 42 51 52 53 54"/>
      <Unknown index="24" dependencies="43 51 52 53 54 55 56 57"/>
      <Unknown index="25" dependencies="43 51 52 53 54 55 56 57"/>
      <Unknown index="26" dependencies="43 51 52 53 54 55 56 57"/>
      <Unknown index="27" dependencies="43 51 52 53 54 55 56 57"/>
      <Unknown index="28" dependencies="32 33 34 36 37 38 39 40 41 55 56 57"/>
      <Unknown index="29" dependencies="32 33 34 36 37 38 39 40 41 55 56 57"/>
      <Unknown index="30" dependencies="32 33 34 36 37 38 39 40 41 55 56 57"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
