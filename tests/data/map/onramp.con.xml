<connections>
  <connection from="main_in" to="main_out" fromLane="0" toLane="0"/>
  <connection from="main_in" to="main_out" fromLane="1" toLane="1"/>
  <connection from="ramp" to="main_out" fromLane="0" toLane="0"/>
</connections>
