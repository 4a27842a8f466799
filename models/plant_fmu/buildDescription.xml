<?xml version="1.0" encoding="UTF-8"?>
<!-- Source-FMU build description (FMI 3.0 layout, also read by FMI 2.0 importers that support it).
     fmu_build.py substitutes @MODEL_IDENTIFIER@. Compile the sources together with the FMI 2.0
     headers (fmi2Functions.h, fmi2FunctionTypes.h, fmi2TypesPlatform.h) on the include path, e.g.
       cc -std=c99 -O2 -ffp-contract=off -fPIC -shared -fvisibility=hidden
          -I<fmi2-headers> -I. quadrotor_model.c fmi2_glue.c -o @MODEL_IDENTIFIER@.so -lm
     -ffp-contract=off (no fused multiply-add) keeps results identical to the Python reference. -->
<fmiBuildDescription fmiVersion="3.0">
  <BuildConfiguration modelIdentifier="@MODEL_IDENTIFIER@" description="quadrotor plant, FMI 2.0 ME + CS">
    <SourceFileSet language="C99" compilerOptions="-O2 -ffp-contract=off">
      <SourceFile name="quadrotor_model.c"/>
      <SourceFile name="fmi2_glue.c"/>
      <IncludeDirectory name="."/>
    </SourceFileSet>
    <Library name="m" external="true" description="C math library (sqrt)"/>
  </BuildConfiguration>
</fmiBuildDescription>
