<?xml version='1.0' encoding='UTF-8'?>
<!-- Copyright 2026 The eha_control authors -->
<!-- SPDX-License-Identifier: Apache-2.0 -->
<!--
PlotJuggler layout of the topic contract (eha_control/contract.py) in the
default namespace /eha: File > Load layout, or plotjuggler -l this file, then
load a bag (docs/analysis.md).  Series are named as PlotJuggler's ROS 2
parsers name them: JointState <topic>/<joint>/position|effort,
FluidPressure <topic>/fluid_pressure, /diagnostics
/diagnostics/<hardware_id>/<status name>/<key>.  test/analysis/test_layouts.py checks
every topic and field against the contract.
-->
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab tab_name="tracking" containers="1">
   <Container>
    <DockSplitter orientation="-" sizes="0.333333;0.333333;0.333333" count="3">
     <DockArea name="piston position and reference [m]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="-1.000000"/>
       <limitY/>
       <curve name="/eha/piston/piston/position" color="#1f77b4"/>
       <curve name="/eha/ftdotc_node/state/y_ref/position" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="tracking error e1 [m]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="-1.000000"/>
       <limitY/>
       <curve name="/eha/ftdotc_node/state/e1/position" color="#1f77b4"/>
      </plot>
     </DockArea>
     <DockArea name="velocity error e2 [m/s], v_ref and v_hat [m/s]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="-1.000000"/>
       <limitY/>
       <curve name="/eha/ftdotc_node/state/e2/position" color="#1f77b4"/>
       <curve name="/eha/ftdotc_node/state/v_ref/position" color="#d62728"/>
       <curve name="/eha/ftdotc_node/state/v_hat/position" color="#2ca02c"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <Tab tab_name="valve and pressure" containers="1">
   <Container>
    <DockSplitter orientation="-" sizes="0.333333;0.333333;0.333333" count="3">
     <DockArea name="valve command u [V], unsaturated">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="-1.000000"/>
       <limitY/>
       <curve name="/eha/valve_command/valve/effort" color="#1f77b4"/>
       <curve name="/eha/ftdotc_node/state/u_unsat/position" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="spool v_e and its estimated rate">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="-1.000000"/>
       <limitY/>
       <curve name="/eha/spool/spool/position" color="#1f77b4"/>
       <curve name="/eha/ftdotc_node/state/spool_rate_hat/position" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="load pressure P_L, chambers P_A, P_B (io.chambers) [Pa]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="-1.000000"/>
       <limitY/>
       <curve name="/eha/load_pressure/fluid_pressure" color="#1f77b4"/>
       <curve name="/eha/ftdotc_node/state/p_a/position" color="#ff7f0e"/>
       <curve name="/eha/ftdotc_node/state/p_b/position" color="#2ca02c"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <Tab tab_name="observer" containers="1">
   <Container>
    <DockSplitter orientation="-" sizes="0.333333;0.333333;0.333333" count="3">
     <DockArea name="d2_hat [m/s^2]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="-1.000000"/>
       <limitY/>
       <curve name="/eha/ftdotc_node/state/d2_hat/position" color="#1f77b4"/>
      </plot>
     </DockArea>
     <DockArea name="d3_hat [Pa/s]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="-1.000000"/>
       <limitY/>
       <curve name="/eha/ftdotc_node/state/d3_hat/position" color="#1f77b4"/>
      </plot>
     </DockArea>
     <DockArea name="d5_hat [1/s^2] and mu">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="-1.000000"/>
       <limitY/>
       <curve name="/eha/ftdotc_node/state/d5_hat/position" color="#1f77b4"/>
       <curve name="/eha/ftdotc_node/state/mu/position" color="#d62728"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <Tab tab_name="timing and diagnostics" containers="1">
   <Container>
    <DockSplitter orientation="-" sizes="0.333333;0.333333;0.333333" count="3">
     <DockArea name="period, compute time, latency [s]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="-1.000000"/>
       <limitY/>
       <curve name="/eha/ftdotc_node/state/period/position" color="#1f77b4"/>
       <curve name="/eha/ftdotc_node/state/compute_time/position" color="#d62728"/>
       <curve name="/eha/ftdotc_node/state/latency/position" color="#2ca02c"/>
      </plot>
     </DockArea>
     <DockArea name="diagnostics: missed periods, observer restarts">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="-1.000000"/>
       <limitY/>
       <curve name="/diagnostics/eha/eha_control: /eha/ftdotc_node/missed_periods" color="#1f77b4"/>
       <curve name="/diagnostics/eha/eha_control: /eha/ftdotc_node/restarts" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="diagnostics: steps">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="-1.000000"/>
       <limitY/>
       <curve name="/diagnostics/eha/eha_control: /eha/ftdotc_node/steps" color="#1f77b4"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <currentTabIndex index="0"/>
 </tabbed_widget>
 <use_relative_time_offset enabled="1"/>
 <Plugins>
  <plugin ID="DataLoad ROS2 bags">
   <use_header_stamp value="true"/>
   <discard_large_arrays value="true"/>
   <max_array_size value="100"/>
   <boolean_strings_to_number value="true"/>
   <remove_suffix_from_strings value="true"/>
  </plugin>
 </Plugins>
 <customMathEquations/>
 <snippets/>
</root>
