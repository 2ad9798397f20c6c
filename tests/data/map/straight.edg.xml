<edges>
  <edge id="AB" from="A" to="B" numLanes="2" speed="13.89"/>
</edges>
