<edges>
  <edge id="main_in" from="A" to="M" priority="5" numLanes="2" speed="33.33"/>
  <edge id="main_out" from="M" to="B" priority="5" numLanes="2" speed="33.33"/>
  <edge id="ramp" from="R" to="M" priority="1" numLanes="1" speed="22.22"/>
</edges>
